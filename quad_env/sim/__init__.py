"""The simulated world: the MuJoCo model and scene, the Simulation, the MuJoCo↔Pinocchio conventions."""
