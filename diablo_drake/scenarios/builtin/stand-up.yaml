# Stand up from crawling (beyond the paper's experiments; the maker's SDK has it): the head
# rests level on its four rollers with the legs folded; at 0.5 s the legs unfold to the
# standing 0.20 m in 2 s with the balance controller in charge, the head leaving the
# rollers at about 0.06 m of leg, and the robot balances to the end.
name: stand-up
duration_s: 5.0
seed: 0
initial: {pose: crawl}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
  - {t: 0.5, mode: stand_up}
terrain: {kind: flat}
sensors: {noise: true}
