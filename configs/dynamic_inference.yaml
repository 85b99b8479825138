# fig:example_inference: a 1-DoF arm steered toward the ball, then the square, then the ball again; the
# objects move in straight lines in opposite directions; uniform prior H_v, T = 30 steps
steps: 600
proprio: {pi_vel: 2.0}
