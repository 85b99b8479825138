# fig:example_circular (top): the hand moves right along a straight line at 1 unit a step
steps: 300
substeps: 4
pi_extrinsic: 3.0
pi_dynamics_free: 0.001     # weak 'no motion' priors on the links the path does not drive
pi_dynamics_orientation: 0.002
