# Paper Fig. 7 (brisker): the shortest 0 -> 2 m/s ramp (smoothstep) that the default controller (speed
# shaper on, as by default; it passes ramps of 1.41 s and longer unchanged) holds within
# Fig. 7's bounds: 2.5 s. Ramps of 2.25-2.4 s still balance but overshoot the speed by more
# than 0.1 m/s; 2.2 s and shorter fall forward, the wheels at their no-load speed (see
# RAMP_CLAIMS in scenarios/claims.py for the arithmetic). Held at 2 m/s for 2 s after.
name: ramp-shortest
duration_s: 5.5
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, speed_mps: 0.0}
  - {t: 3.0, speed_mps: 2.0}
terrain: {kind: flat}
sensors: {noise: true}
