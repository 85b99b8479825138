# Gymnasium Reacher-v5 (needs pcaif[gym]): 100 episodes (env i seeded 100 + i), torque-driven, beside an IK + PD controller
posture: {max_speed: 0.0, gain: 0.34, pi_dynamics: 10.0}  # the reward charges |a|² every step: a slower spring, capped by braking only
actuator: {response_steps: 20.0}                          # the intention carries the acceleration; a weak velocity reflex
proprio: {pi: 100.0, pi_vel: 100.0}                       # noise-free angles and velocities: the belief is the observed state
integrator: {method: implicit}                            # stable at these precisions in one step
