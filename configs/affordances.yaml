# fig:example_modulation: 3-DoF arm (300/200/100); touch the ball, then track the square; both move
# in straight lines at about 1.7 units a step (the reference's speed)
lengths: [300.0, 200.0, 100.0]
ball_velocity: [-0.6, 1.6]
square_velocity: [1.7, 0.0]
steps: 300
