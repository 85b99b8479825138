# Gymnasium Reacher-v5 (needs pcaif[gym]): 100 episodes (env i seeded 100 + i), torque-driven, beside an IK + PD controller
posture: {gain: 0.42, pi_dynamics: 10.0}                # a spring of 9.5 rad/s (docs/scaling.md)
actuator: {response_steps: 20.0, limit: 0.4}              # the intention carries the acceleration; |a| <= 0.4: the reward's effort price (docs/scaling.md)
proprio: {pi: 100.0, pi_vel: 100.0}                       # noise-free angles and velocities: the belief is the observed state
integrator: {method: implicit}                            # stable at these precisions in one step
