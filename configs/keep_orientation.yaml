# fig:example_maintain: reach the ball while the hand keeps its initial orientation (90°)
steps: 800
