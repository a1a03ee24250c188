# Paper Sec. III-A with Table II's heat: 4 kg carried standing, at 34 C ambient (the paper's
# 3 h figure's). Standing still at 0.20 m (0 .. 6 s), then at longer legs, each held 4 s:
# 0.22 m (ramped 6 .. 7 s), 0.24 m (10 .. 11 s), 0.26 m (14 .. 15 s). The thermal rows take
# each hold's copper losses and repeat them (scenarios/thermal_claims.py).
name: payload-standing-34c
duration_s: 18.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 6.0, leg_length_m: 0.20}
  - {t: 7.0, leg_length_m: 0.22}
  - {t: 10.0, leg_length_m: 0.22}
  - {t: 11.0, leg_length_m: 0.24}
  - {t: 14.0, leg_length_m: 0.24}
  - {t: 15.0, leg_length_m: 0.26}
terrain: {kind: flat}
world: {ambient_c: 34.0}
payload_kg: 4.0
sensors: {noise: true}
