# Paper Fig. 8 (real robot): hold the head at 1.0 rad pitch while tracking 2 m/s; pitch
# within 1.0 +- 0.15 rad, pendulum within -0.5 .. 0.3 rad. The head is pitched first
# (0.5 .. 2.0 s), then the speed ramped as in straight-2ms (2.0 .. 5.0 s) and held to 7 s.
name: pitch-hold
duration_s: 7.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, pitch_rad: 0.0}
  - {t: 2.0, pitch_rad: 1.0, speed_mps: 0.0}
  - {t: 5.0, speed_mps: 2.0}
terrain: {kind: flat}
sensors: {noise: true}
