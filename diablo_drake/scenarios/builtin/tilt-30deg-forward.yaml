# Balance within about 30 deg (paper Sec. VI): recovers from a 0.52 rad (30 deg) forward rod
# tilt. Standing still at 0.20 m, started at rest with the hips ahead of the wheels, sensor
# noise and IMU biases on: the robot must catch itself and settle.
# The rods settle at about -0.088 rad (the head's CoM 2 cm ahead of the hips), so the
# start is 0.61 rad (35 deg) ahead of it.
name: tilt-30deg-forward
duration_s: 5.0
seed: 0
initial: {pendulum_rad: 0.52, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
terrain: {kind: flat}
payload_kg: 0.0
pushes: []
sensors: {noise: true}
