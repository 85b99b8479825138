# fig:example_inference: a 1-DoF arm steered toward the ball, then the square, then the ball again;
# the objects move in straight lines in opposite directions; uniform prior H_v, T = 30 steps
window: 30
prior: [0.5, 0.5]
switch_steps: [200, 400]
steps: 600
