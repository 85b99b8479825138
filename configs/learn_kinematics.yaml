# recover the limb lengths of a 4-DoF arm (100/140/180/80) from 2000 noisy samples
# (--set learn_weights=true: the full transformation weights instead; --set angle_offsets_deg=[10,-15,20,5]:
# data from miscalibrated encoders)
integrator: {dt: 0.2}
