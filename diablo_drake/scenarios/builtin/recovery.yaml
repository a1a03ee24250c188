# Fall recovery (beyond the paper's experiments; the paper's software has a fall recovery
# controller): standing, a 150 N shove on the head for 0.3 s at 1 s knocks the robot over;
# the supervisor's safe mode lets it down onto its rollers, and once it lies level and
# still the mode manager folds the legs into the crawl pose, stands up and balances.
name: recovery
duration_s: 9.0
seed: 0
initial: {pendulum_rad: 0.0, pitch_rad: 0.0, leg_length_m: 0.20}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0, leg_length_m: 0.20, pitch_rad: 0.0,
     roll_rad: 0.0, split_rad: 0.0}
terrain: {kind: flat}
pushes: [{t: 1.0, duration_s: 0.3, force_n: [150.0, 0.0, 0.0]}]
sensors: {noise: true}
