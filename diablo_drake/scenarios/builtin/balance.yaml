# Stand still at 0.20 m leg length, started from a 0.1 rad pendulum tilt (hips 2 cm ahead
# of the wheels), sensor noise and IMU biases on. The pendulum settles near -0.085 rad: the
# head's CoM sits 2 cm ahead of the hips, so the rods lean back to put it over the wheels.
name: balance
duration_s: 5.0
seed: 0
initial: {pendulum_rad: 0.1, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
terrain: {kind: flat}
payload_kg: 0.0
pushes: []
sensors: {noise: true}
