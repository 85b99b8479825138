# recover the limb lengths of a 4-DoF arm (100/140/180/80) from 2000 noisy samples
true_lengths: [100.0, 140.0, 180.0, 80.0]
samples: 2000
noise_angle_deg: 0.5
noise_position: 2.0
epochs: 20
learn_weights: false  # true: learn the full transformation weights instead of the lengths
angle_offsets_deg: []  # e.g. [10, -15, 20, 5]: the generating encoders read with offsets
