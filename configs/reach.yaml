# fig:example_reaching: 1-DoF, rho = 120 deg, belief from -40 deg, Pi_eta,x = 0 (no prior term), dt 0.3
steps: 150
