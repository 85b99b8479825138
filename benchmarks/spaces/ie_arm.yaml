# The IE arm's precisions and gains on random_reach, the search that found the defaults of pcaif.bodies
# (docs/ie_arm.md), for `pcaif tune` (README, "Sweeps"):
#   pcaif tune random_reach --space benchmarks/spaces/ie_arm.yaml --set steps=400 \
#       --metric success_rate --direction maximize --trials 50 --seed 1
# (the hand-written search it replaces, benchmarks/tune_ie.py, drew these log-uniformly and scored
# success_rate - 0.001 * mean_steps_to_reach; pcaif tune optimises one metric of metrics.json)
body.length_unit: log:60:250
ie.pi_extrinsic: log:0.1:1.5
ie.link_orders: [1, 2]
vision.pi_links: log:0.005:0.5
proprio.pi: log:0.3:3
proprio.pi_vel: log:0.03:1.5
proprio.dt_action: log:0.5:4
attractor.gain: log:0.2:2
attractor.pi: log:0.3:3
attractor.pi_free: log:0.003:0.3
attractor.pi_orientation: log:0.003:0.3
