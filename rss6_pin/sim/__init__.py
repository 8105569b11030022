"""The closed loop on the exact plant: the controller protocol, the declared assumptions and the sampled
simulation, with its compiled per-step and per-loop forms."""
