# a stiffer IE link (Π_e 3 instead of 0.75): an error crosses the levels of a deep tree faster; the IE arm
# takes as many Euler substeps as its curvature asks (docs/scaling.md)
ie: {pi_extrinsic: 3.0}
