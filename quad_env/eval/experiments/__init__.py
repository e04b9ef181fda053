"""The paper's experiments in simulation: one module per experiment (scenario, rollout, metrics, plot)."""
