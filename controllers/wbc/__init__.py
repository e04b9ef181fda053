"""The whole-body controllers: the paper's (P.C.), the HQP baseline, the QP, the estimators, the compiled tick."""
