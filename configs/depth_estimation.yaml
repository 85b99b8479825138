# fig:example_camera (Priorelli 2023c): two eyes 80 apart, focal length 10, verge on a target and infer its depth;
# one random target per batch element, 50-250 ahead within ±25°
batch_size: 8
steps: 400
target_coordinates: inverse_depth   # or depth: (x, depth), needs ~2000 steps
baseline: 80.0
focal_length: 10.0
depth_range: [50.0, 250.0]
azimuth_deg: 25.0
