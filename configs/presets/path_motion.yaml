# the hand follows a path: weak 'no motion' priors on the links the path does not drive, so that the
# commanded velocity passes through every level of the chain
body:
  length_unit: 150.0
  init_deg: [30.0, 60.0, 60.0, 30.0]
attractor: {pi_free: 0.001, pi_orientation: 0.002}
# the stiff IE link (stiff_ie) in one exponential step a plant step, its Hessian every 4 steps: stable without
# substeps, and the commanded motion is not slowed as by the linearly implicit step (docs/integrators.md)
integrator: {substeps: 1, method: exponential, hessian_every: 4}
