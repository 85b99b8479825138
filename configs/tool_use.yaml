# issue 15, fig:example_tool_use: a 4-DoF arm (100/140/180/80, from -40, 0, 0, 0) grasps a stick of length 200
# (near end at (350, 300), heading 30°, drifting at 0.5 a step) by its near end and keeps its far end on a ball
# moving at 1 a step from (-300, 300); the stick's length belief starts at 120. --set seeds=10 runs ten scenes at
# once (seeds 0-9). Every setting is the task's default.
