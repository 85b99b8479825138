# fig:example_tracking: target from 60 deg at +0.8 deg a step; beliefs from 0 deg; Pi_eta,x = Pi_eta,v = 0.
# Every setting is the task's default.
