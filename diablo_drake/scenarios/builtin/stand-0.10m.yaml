# Standing crouched at 0.10 m, no payload, at the motors' rating ambient (25 C): the knees'
# lever is long there, and the thermal row repeats the losses of 1 .. 6 s until the
# windings reach their limit (scenarios/thermal_claims.py).
name: stand-0.10m
duration_s: 6.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.10}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.10, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
terrain: {kind: flat}
world: {ambient_c: 25.0}
sensors: {noise: true}
