"""The robot's rigid-body dynamics: the Pinocchio model, the compiled tree algorithms, the per-tick terms."""
