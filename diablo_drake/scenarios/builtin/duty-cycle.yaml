# A representative duty cycle for the paper's "3 hours at 34 C" (Sec. III-A): standing
# (0 .. 4 s), driving at 1 m/s (ramped 4 .. 6 s, held to 10 s, ramped down by 12 s), turning on
# the spot at 1 rad/s (ramped 12.5 .. 13.5 s, held to 16 s, down by 17 s), standing to 20 s.
# The thermal row repeats its losses from 1 s to the end for 3 h (scenarios/thermal_claims.py).
name: duty-cycle
duration_s: 20.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 4.0, speed_mps: 0.0}
  - {t: 6.0, speed_mps: 1.0}
  - {t: 10.0, speed_mps: 1.0}
  - {t: 12.0, speed_mps: 0.0}
  - {t: 12.5, yaw_rate_radps: 0.0}
  - {t: 13.5, yaw_rate_radps: 1.0}
  - {t: 16.0, yaw_rate_radps: 1.0}
  - {t: 17.0, yaw_rate_radps: 0.0}
terrain: {kind: flat}
world: {ambient_c: 34.0}
sensors: {noise: true}
