# Yaw-rate tracking, 1 rad/s: turning on the spot (1 .. 4 s), then while moving at 1 m/s
# (speed ramped 4 .. 6 s, turning held to 9 s).
name: yaw-turn
duration_s: 9.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, yaw_rate_radps: 0.0}
  - {t: 1.0, yaw_rate_radps: 1.0}
  - {t: 4.0, speed_mps: 0.0}
  - {t: 6.0, speed_mps: 1.0}
terrain: {kind: flat}
sensors: {noise: true}
