# A 2 cm step (a door sill, h/R = 0.21) across both tracks at x = 1.5 m, approached at
# 0.8 m/s: the wheels climb it and roll down its far side without a hop (the step reflex,
# control/step_reflex.py, must not fire: the impact costs 27 % of the command, the reflex
# needs 42 %). Without the airborne gate and the kept legs it fell: the drop off the far side read as a flight that
# pulled the legs in and stopped the wheels.
name: step-2cm
duration_s: 5.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.2, speed_mps: 0.0}
  - {t: 1.7, speed_mps: 0.8}
terrain: {kind: step, height_m: 0.02, start_x_m: 1.5}
sensors: {noise: true}
