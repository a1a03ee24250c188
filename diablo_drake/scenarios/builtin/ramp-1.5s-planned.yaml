# Paper Fig. 7 (brisker), planned: a 1.5 s ramp to 2 m/s (smoothstep, as the paper's accelerations are brisk)
# with the planned lean (controllers.lean_planning, control/balance.py PlannedBalanceLaw):
# the LQR tracks the design model's flat-output reference, the rod leaning ahead as the
# wheels first roll back, and the plan's approach to 2 m/s kept inside the wheels' torque
# envelope. The default controller falls on this ramp. Held at 2 m/s for 2 s after.
name: ramp-1.5s-planned
duration_s: 4.5
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, speed_mps: 0.0}
  - {t: 2.0, speed_mps: 2.0}
terrain: {kind: flat}
sensors: {noise: true}
controllers:
  lean_planning: {enabled: true}
