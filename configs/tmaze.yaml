# T-maze (sec:dyn_plan): 20 trials of three observations, two-step policies, a fair context
steps: 60
