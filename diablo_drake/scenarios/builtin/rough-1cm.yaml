# 10 s over 1 cm rough ground at 1 m/s: from x = 0.5 m, 12 m by 1 m of ground tiled with
# seeded boxes (terrain kind rough: footprints 0.10-0.30 m, heights 0-1 cm, h/R up to 0.11),
# driven straight at 1 m/s. `montecarlo rough-1cm` draws a new tiling per run (its seed).
name: rough-1cm
duration_s: 10.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.2, speed_mps: 0.0}
  - {t: 1.7, speed_mps: 1.0}
terrain:
  kind: rough
  rough: {seed: 0, height_min_m: 0.0, height_max_m: 0.01, footprint_min_m: 0.10,
          footprint_max_m: 0.30, start_x_m: 0.5, length_m: 12.0, width_m: 1.0}
sensors: {noise: true}
