# fig:example_tracking: target from 60 deg at +0.8 deg a step; beliefs from 0 deg; Pi_eta,x = Pi_eta,v = 0
target_start_deg: 60.0
target_speed_deg: 0.8
belief_init_deg: 0.0
cause_orders: 2
steps: 300
