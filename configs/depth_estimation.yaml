# fig:example_camera (Priorelli 2023c): two eyes 80 apart, focal length 10, verge on a target and infer its
# depth; one random target per batch element, 50-250 ahead within ±25°
batch_size: 8
steps: 400
