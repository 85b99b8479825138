# issue 15, fig:example_grasping: a 4-DoF arm (100/140/180/40) with a two-finger hand (thumb and index, 70 + 60
# each) picks a ball bouncing in a 2600 x 1600 box at 40/6 units a step and places it within 20 of a goal.
# --set seeds=10 runs ten scenes at once (seeds 0-9). Every setting is the task's default.
