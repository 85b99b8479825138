# a stiffer IE link (Π_e 3 instead of 0.75), integrated in four Euler steps a plant step to stay stable
integrator: {substeps: 4}
ie: {pi_extrinsic: 3.0}
