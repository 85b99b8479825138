# fig:example_circular (top): the hand moves right along a straight line at 1 unit a step
presets: [stiff_ie, path_motion]
