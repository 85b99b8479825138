# Gymnasium Reacher-v5 (needs pcaif[gym]): 100 episodes (env i seeded 100 + i), torque-driven, beside an IK + PD controller
# a reach within the 50-step episode: faster joints and a slower (less chattering) torque reflex than the defaults
posture: {max_speed: 0.6, gain: 1.0}
actuator: {response_steps: 4.0}
