# fig:example_circular (bottom): the hand goes once around a circle of radius 80 (1 unit a step)
presets: [stiff_ie, path_motion]
steps: 500
