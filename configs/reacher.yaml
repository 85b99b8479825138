# Gymnasium Reacher-v5 (needs pcaif[gym]): 100 episodes (env i seeded 100 + i), torque-driven, beside an IK + PD controller
posture: {max_speed: 0.0, gain: 1.0}  # torque joints: only the braking cap; the 50-step episode needs speed
actuator: {response_steps: 6.0}       # a gentler torque reflex: the reward charges |a|² every step
proprio: {pi: 3.0}                    # noise-free angles: the belief stays at the observed posture
