# fig:example_matrix: 23-DoF body (pelvis root: spine, head, two arms, two legs; models/human_body.py); both
# fingertips and the head to targets while a ball sweeps in from the right and bounces back
steps: 800
reach_tolerance: 15.0
targets:
  - {name: target_left, start: [-130.0, 210.0], link: l_fingers}
  - {name: target_right, start: [140.0, 180.0], link: r_fingers}
  - {name: target_head, start: [-30.0, 175.0], link: head}
obstacles:
  - {name: ball, start: [260.0, 105.0], velocity: [-1.0, 0.0], radius: 20.0, bounds: [10.0, 0.0, 300.0, 300.0]}
