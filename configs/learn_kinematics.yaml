# recover the limb lengths of a 4-DoF arm (100/140/180/80) from 2000 noisy samples
true_lengths: [100.0, 140.0, 180.0, 80.0]
samples: 2000
noise_angle_deg: 0.5
noise_position: 2.0
epochs: 20
