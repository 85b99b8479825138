# the hand follows a path: weak 'no motion' priors on the links the path does not drive, so that the
# commanded velocity passes through every level of the chain
body:
  length_unit: 150.0
  init_deg: [30.0, 60.0, 60.0, 30.0]
attractor: {pi_free: 0.001, pi_orientation: 0.002}
