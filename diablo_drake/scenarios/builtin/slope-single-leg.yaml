# Paper Fig. 9: one wheel (left) runs up a 30 deg ramp onto a plateau and down again while
# the robot moves forward at 0.5 m/s; height and roll controllers keep the head level
# (paper: roll variation within 0.1 rad). The plateau is 1.5 m long, 8 cm high.
name: slope-single-leg
duration_s: 8.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, speed_mps: 0.0}
  - {t: 1.5, speed_mps: 0.5}
terrain: {kind: slope, angle_deg: 30.0, height_m: 0.08, side: left, start_x_m: 0.5}
sensors: {noise: true}
