# The 8 cm step of `obstacle`, crossed with a running jump timed by the operator (in
# `obstacle` the step reflex hops instead): approach at 1 m/s, the operator asks for a jump at 1.07 s, the robot crouches and
# thrusts on the move, clears the edge in the air, lands on the step, rolls off its far side
# and balances on. The robot has no perception, so the jump is timed by the operator, as a
# teleoperated DIABLO's would be: with the motor envelope of Table II, asked at 1.04 .. 1.09 s
# it crosses (seed 0; seeds 1 and 2 cross at 1.06 .. 1.09 s and fall at 1.04 s); asked at
# 1.03 s or earlier, or at 1.10 s or later, it falls (scripts/measure_results.py). 1.07 s is
# the middle of the window. The step reflex never fires here (it starts only from balance).
name: obstacle-jump
duration_s: 5.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.2, speed_mps: 0.0}
  - {t: 1.0, speed_mps: 1.0}
  - {t: 1.07, mode: jump}
terrain: {kind: step, height_m: 0.08, start_x_m: 1.5}
sensors: {noise: true}
