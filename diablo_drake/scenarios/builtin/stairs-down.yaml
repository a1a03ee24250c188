# Three 5 cm stairs down at 0.5 m/s: the robot starts on the top landing (15 cm up, its edge
# at x = 1.0 m), and goes down three edges with 0.30 m treads between them (terrain kind
# stairs), no jump in the commands. At 0.5 m/s a tread takes 0.6 s, the fall off each edge
# 0.10 s.
name: stairs-down
duration_s: 7.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.2, speed_mps: 0.0}
  - {t: 1.2, speed_mps: 0.5}
terrain:
  kind: stairs
  stairs: {direction: down, count: 3, rise_m: 0.05, run_m: 0.30, start_x_m: 1.0,
           landing_m: 2.0}
sensors: {noise: true}
