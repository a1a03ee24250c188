# Sit down from balancing onto the rollers (beyond the paper's experiments): at 0.5 s the
# legs fold from 0.20 m to the crawl pose in 2 s with the balance controller in charge,
# the head landing level on its rollers, then crawl (legs held folded, wheels still).
name: sit-down
duration_s: 4.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, mode: sit_down}
terrain: {kind: flat}
sensors: {noise: true}
