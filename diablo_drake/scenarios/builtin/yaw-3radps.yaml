# Yaw-rate tracking at 3 rad/s on the spot (beyond yaw-turn's 1 rad/s): standing at 0.20 m,
# the yaw-rate command ramped 0 .. 3 rad/s over 1.0 .. 2.0 s and held to 6 s. Each wheel then
# rolls at 3 x 0.24125 m = 0.72 m/s (34 % of its no-load speed, analysis/envelope_bounds.py).
name: yaw-3radps
duration_s: 6.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 1.0, yaw_rate_radps: 0.0}
  - {t: 2.0, yaw_rate_radps: 3.0}
terrain: {kind: flat}
sensors: {noise: true}
