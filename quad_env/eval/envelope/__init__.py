"""The robustness envelope: how far each controller and gait goes before it falls, found by bisection over
seeded rollouts run in parallel (a local process pool, or Ray tasks)."""
