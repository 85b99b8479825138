# fig:example_modulation: 3-DoF arm (300/200/100); touch the ball, then track the square; both move in
# straight lines at about 1.7 units a step (the reference's speed) and bounce off the walls of the reference's
# window (workspace); they are seen within the arm's reach (ReachSensor). Every setting is the task's default.
