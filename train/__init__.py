"""Training entry points: learning a body model's parameters by minimising the agents' free energy."""
