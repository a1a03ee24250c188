# Balance within about 30 deg (paper Sec. VI): recovers from a rod tilt 30 deg behind the
# balance trim. Standing still at 0.20 m, started at rest with the hips behind the wheels,
# sensor noise and IMU biases on: the robot must catch itself and settle. The rods settle at
# about -0.088 rad (the head's CoM 2 cm ahead of the hips), so 30 deg (0.52 rad) behind the
# trim is -0.61 rad from vertical (tilt-30deg-forward starts 0.52 rad ahead of vertical,
# 0.61 ahead of the trim: each is at least 30 deg from both).
name: tilt-30deg-backward
duration_s: 5.0
seed: 0
initial: {pendulum_rad: -0.61, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
terrain: {kind: flat}
payload_kg: 0.0
pushes: []
sensors: {noise: true}
