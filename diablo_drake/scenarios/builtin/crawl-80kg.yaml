# Paper Sec. III-A: "carries 80 kg crawling". Seated on the rollers (crawl mode, legs
# folded) with an 80 kg box on the head, the robot rolls forward on its wheels and rollers:
# still 0 .. 1 s, speed ramped to 0.4 m/s over 1 .. 2 s, held to 4 s, ramped down to 0 by
# 5 s (1.2 m commanded), still to 6 s. Sensor noise on.
name: crawl-80kg
duration_s: 6.0
seed: 0
initial: {pose: crawl}
commands:
  - {t: 0.0, speed_mps: 0.0, yaw_rate_radps: 0.0}
  - {t: 1.0, speed_mps: 0.0}
  - {t: 2.0, speed_mps: 0.4}
  - {t: 4.0, speed_mps: 0.4}
  - {t: 5.0, speed_mps: 0.0}
terrain: {kind: flat}
payload_kg: 80.0
sensors: {noise: true}
