# The spacewalk of Fig. 10 at 1 m/s instead of 2 m/s (below the paper's speed): the split
# angle's sinusoid moves each wheel +-0.31 m/s about the robot's speed at 1 Hz, which at
# 2 m/s puts one wheel past the motors' 2.15 m/s no-load speed; at 1 m/s it fits. Speed
# ramped 0.5 .. 2.5 s; the wave (growing in over its first period) from 3.5 s, at speed.
name: spacewalk-1ms
duration_s: 7.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, speed_mps: 0.0}
  - {t: 2.5, speed_mps: 1.0}
split_wave: {amplitude_rad: 0.5, frequency_hz: 1.0, start_s: 3.5}
terrain: {kind: flat}
sensors: {noise: true}
