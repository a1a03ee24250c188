# Paper Fig. 10: a sinusoidal split-angle command reaching 0.5 rad while moving at 2 m/s.
# The speed ramps as in straight-2ms (0.5 .. 3.5 s); the wave (growing in over its first
# period) starts at 4.5 s, at speed.
name: spacewalk
duration_s: 8.5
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
