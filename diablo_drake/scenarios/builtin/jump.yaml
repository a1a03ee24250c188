# A vertical jump (beyond the paper's experiments; the paper's software has a jump
# controller): at 1 s crouch to 0.07 m (0.5 s), thrust with the knees at the motors'
# envelope to 0.25 m, pull the legs in while in the air and out again to land at 0.22 m
# with the height controller as the damper, rise back to 0.20 m and balance. The highest
# wheel clearance the envelope allows is in docs/jump.md (`diablo-drake jump-limit`). The
# robot lands about 0.2 m behind where it jumped; the balance's slow position loop (-0.5 rad/s)
# brings it back over the next 4 s, which the run covers.
name: jump
duration_s: 7.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 1.0, mode: jump}
terrain: {kind: flat}
sensors: {noise: true}
