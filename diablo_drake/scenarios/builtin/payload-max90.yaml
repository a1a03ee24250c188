# 90 % of the heaviest standing payload the motor envelope allows: standing still at 0.20 m
# with the payload on the head, sensor noise on. The bound (17.45 kg: the knees reach the
# envelope's 17 N m zero-speed ceiling first; analysis/envelope_bounds.py,
# standing_payload_bound("peak")) is arithmetic; payload_kg below is 0.9 x it rounded to 0.1 kg
# (tests/test_envelope_bounds.py checks it). The knees then hold about 16.1 N m each, above
# the rated 9.6 N m continuous: a short hold, not a load to carry indefinitely.
name: payload-max90
duration_s: 5.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
terrain: {kind: flat}
payload_kg: 15.7
sensors: {noise: true}
