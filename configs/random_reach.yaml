# 4-DoF IE arm (100/140/180/80), 20 random reachable targets, one per batch element; --set mode=static|moving|avoid
batch_size: 20
steps: 600
body:
  length_unit: 150.0
  init_deg: [90.0, 0.0, 0.0, 0.0]
integrator: {substeps: 16}     # keeps the stiff IE link below stable
ie: {pi_extrinsic: 10.0}
attractor: {pi: 4.0, gain: 1.0}
joint_limits: {pi: 10.0}       # the ±180° joints: a belief past a limit leaves the hand behind
proprio: {dt_action: 3.0}      # a faster reflex arc
vision: {pi_objects_vel: 4.0}  # trust the seen target velocity more
planner: {enabled: true, pi: 10.0, speed: 0.4}  # acts in avoid mode: a path of postures around the obstacle
