# A 60 s drive at 1 m/s on flat ground (noise on): the heading drift while driving, on
# both engines (docs/estimation.md): diablo-drake crosscheck examples/drive-1ms-60s.yaml
name: drive-1ms-60s
duration_s: 60.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, speed_mps: 0.0}
  - {t: 2.0, speed_mps: 1.0}
terrain: {kind: flat}
sensors: {noise: true}
