# fig:example_reachavoid: 4-DoF arm (100/140/180/80) reaches the ball and avoids the square
lengths: [100.0, 140.0, 180.0, 80.0]
init_deg: [90.0, 0.0, 0.0, 0.0]
steps: 400
substeps: 4
pi_extrinsic: 3.0
plan_path: true      # plan a path of postures around the square before moving, and follow it
pi_plan: 4.0
plan_speed: 0.4      # radians per unit time along the path
plan_margin: 30.0    # the plan penalises links nearer than this to the square's edge
