# The 8 cm step of `obstacle`, crossed with a running jump (beyond rolling into it, which
# trips): approach at 1 m/s, the operator asks for a jump at 1.02 s, the robot crouches and
# thrusts on the move, clears the edge in the air, lands on the step, rolls off its far side
# and balances on. The robot has no perception, so the jump is timed by the operator, as a
# teleoperated DIABLO's would be: asked at 1.00 .. 1.05 s it crosses (seeds 0-2 at 1.05 s),
# from 1.06 s the wheels meet the edge before takeoff and it falls (seed 0:
# scripts/measure_results.py); 1.02 s is inside that window.
name: obstacle-jump
duration_s: 5.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.2, speed_mps: 0.0}
  - {t: 1.0, speed_mps: 1.0}
  - {t: 1.02, mode: jump}
terrain: {kind: step, height_m: 0.08, start_x_m: 1.5}
sensors: {noise: true}
