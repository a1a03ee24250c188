# An 8 cm drop at 1 m/s: the robot starts on a plateau 8 cm high (terrain kind drop, its
# edge at x = 1.5 m) and drives off its edge onto the ground, no jump in the commands. The
# wheels leave the edge at 1 m/s and fall 8 cm (0.13 s in free fall, sqrt(2 h / g)), and the
# robot lands and drives on.
name: drop-8cm
duration_s: 5.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.2, speed_mps: 0.0}
  - {t: 1.7, speed_mps: 1.0}
terrain: {kind: drop, drop: {height_m: 0.08, edge_x_m: 1.5, back_x_m: -2.0}}
sensors: {noise: true}
