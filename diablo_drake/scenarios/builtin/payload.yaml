# Paper Sec. II: 4 kg carried on the head standing; here standing (0 .. 2 s) and then moving
# at 1 m/s (ramped 2 .. 4 s, held to 6 s). The payload is a point mass on top of the head.
name: payload
duration_s: 6.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 2.0, speed_mps: 0.0}
  - {t: 4.0, speed_mps: 1.0}
terrain: {kind: flat}
payload_kg: 4.0
sensors: {noise: true}
