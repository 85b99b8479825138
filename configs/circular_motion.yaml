# fig:example_circular (bottom): the hand goes once around a circle of radius 80 (1 unit a step)
steps: 500
