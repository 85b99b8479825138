# Sec. 3.2: 8-DoF IE tree (a 4-link arm, two 2-link fingers on the palm; models/deep_reach.py); the index
# fingertip reaches the ball
steps: 800
targets:
  - {name: ball, start: [220.0, 120.0], link: index2}
