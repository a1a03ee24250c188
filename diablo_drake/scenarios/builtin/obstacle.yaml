# Paper Sec. II, "easily traverse obstacles of up to 8 cm", by the step reflex: an 8 cm step
# across both tracks at x = 1.5 m, approached at 1 m/s, no jump in the commands; the reflex
# (control/step_reflex.py) feels the wheels stop at the edge and hops onto it.
name: obstacle
duration_s: 5.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.2, speed_mps: 0.0}
  - {t: 1.7, speed_mps: 1.0}
terrain: {kind: step, height_m: 0.08, start_x_m: 1.5}
sensors: {noise: true}
