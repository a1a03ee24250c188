# Paper Fig. 10 at 1 Hz: the split wave (0.5 rad) at 2 m/s, expected to fall, to show what
# the frequency costs. With the heading held the split moves each wheel +-L cos(theta) s'/2
# = +-0.20 x 0.997 x 1.57 = +-0.31 m/s about the robot: one wheel would need 2.31 m/s, past
# the motors' 2.15 m/s no-load speed, and its motor turns relative to the shin, which turns
# with the rod (s'/2 = 1.57 rad/s): 24.7 + 1.6 = 26.3 rad/s, 114 % of the no-load 23.0 rad/s.
# The speed ramps as in straight-2ms (0.5 .. 3.5 s); the wave (growing in over its first
# period) starts at 4.5 s, at speed, and runs two full periods after it.
name: spacewalk-1hz
duration_s: 7.5
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, speed_mps: 0.0}
  - {t: 3.5, speed_mps: 2.0}
split_wave: {amplitude_rad: 0.5, frequency_hz: 1.0, start_s: 4.5}
terrain: {kind: flat}
sensors: {noise: true}
