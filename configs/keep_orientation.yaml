# fig:example_maintain: reach the ball while the hand keeps its initial orientation (90°); a bounded hand
# speed keeps the orientation error small
steps: 800
body:
  length_unit: 150.0
  init_deg: [60.0, 30.0, 30.0, -30.0]
attractor: {max_speed: 0.15}
targets:
  - {name: ball, start: [200.0, 250.0], link: -1}
