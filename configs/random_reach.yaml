# 4-DoF IE arm (100/140/180/80), 20 random reachable targets, one per batch element (DESIGN.md §5)
mode: static          # static | moving | avoid
batch_size: 20
steps: 600
lengths: [100.0, 140.0, 180.0, 80.0]
init_deg: [90.0, 0.0, 0.0, 0.0]
success_tolerance: 7.5
substeps: 16         # Euler steps per plant step: keep the stiff IE link (pi_extrinsic 10) stable
pi_extrinsic: 10.0
pi_dynamics: 4.0
attractor_gain: 1.0
pi_limits: 10.0      # keep the believed angles inside the joint limits
dt_action: 3.0
pi_objects_vel: 4.0
plan_path: true      # avoid mode: plan a path of postures around the obstacle, then follow it
pi_plan: 10.0
plan_speed: 0.4
