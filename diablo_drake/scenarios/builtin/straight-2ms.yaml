# Paper Fig. 7 (simulation): track 2 m/s for 2 s on flat ground; pendulum within 0.5 rad,
# head pitch within 0.02 rad. The speed is ramped over 3 s (smoothstep): at 2 m/s the wheels
# run at 93 % of their 2.15 m/s no-load speed, the envelope leaves 1.4 N m per wheel for
# driving; the shortest ramp that meets Fig. 7 is 2.5 s (ramp-shortest; docs/design.md, findings).
# Held at 2 m/s from 3.5 s to 5.5 s.
name: straight-2ms
duration_s: 6.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, speed_mps: 0.0}
  - {t: 3.5, speed_mps: 2.0}
terrain: {kind: flat}
sensors: {noise: true}
