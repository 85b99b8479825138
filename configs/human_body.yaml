# fig:example_matrix: 23-DoF body (pelvis root: spine, head, two arms, two legs; models/human_body.py);
# both fingertips and the head to targets while a ball sweeps in from the right and bounces back
steps: 800
reach_tolerance: 15.0
substeps: 4
pi_extrinsic: 3.0
