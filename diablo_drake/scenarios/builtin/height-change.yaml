# From the standing leg length (0.20 m) down to the creeping range (0.06 m, the lowest the
# legs reach) and back, balancing throughout: 1.5 s down, 1 s low, 1.5 s up.
name: height-change
duration_s: 6.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, leg_length_m: 0.20}
  - {t: 2.0, leg_length_m: 0.06}
  - {t: 3.0, leg_length_m: 0.06}
  - {t: 4.5, leg_length_m: 0.20}
terrain: {kind: flat}
sensors: {noise: true}
