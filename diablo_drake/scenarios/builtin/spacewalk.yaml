# Paper Fig. 10: a 0.2 Hz split wave reaching 0.5 rad while moving at 2 m/s.
# The paper gives no frequency; this row runs 0.2 Hz, the only frequency of the spacewalk
# map (scripts/spacewalk_map.py, docs/reproduction/spacewalk_map.png: 0.2 .. 1 Hz x 1 .. 2 m/s)
# that completes at 2 m/s with the heading held: 0.3 Hz and above fall within two periods
# (0.5 Hz completes one and falls in the second). The margin is thin: each wheel moves
# +-L cos(theta) s'/2 = +-0.06 m/s about the robot at 0.2 Hz, 2.06 m/s of the 2.15 m/s
# no-load, and its motor, turning relative to the shin, peaks near 99 % of its no-load
# speed. The speed ramps as in straight-2ms (0.5 .. 3.5 s); the wave (growing in over its
# first period, 5 s) starts at 4.5 s, at speed, and runs two full periods after it.
name: spacewalk
duration_s: 19.5
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, speed_mps: 0.0}
  - {t: 3.5, speed_mps: 2.0}
split_wave: {amplitude_rad: 0.5, frequency_hz: 0.2, start_s: 4.5}
terrain: {kind: flat}
sensors: {noise: true}
