"""Standalone evaluation: quad-eval (experiments, envelope, report), quad-bench, the rollout driver."""
