"""The trot's measured command grid (:class:`controllers.gaits.commands.HeldGrid`): which (vx, vy, yaw rate) held.

Measured with ``quad-eval --experiment envelope --limits command_grid --rows pc_trot`` (ANYmal B, the P.C. with
``trot_controller_config``'s gains, flat floor μ 1, the controller told 0.5; 10 s from a standing reset on reset seeds
0–4; a point held when on every seed there was no fall and no lost control (40 consecutive QP fallbacks), a velocity
error ‖v̄_xy − v_cmd‖ below 0.15 m/s and a yaw-rate error below 0.15 rad/s, means from 1.5 s in the heading frame of
each instant). The evidence, every point's result per seed: ``docs/results/command_grid/envelope.json``
(``tests/test_command_grid.py`` holds this table to it; regenerate it with ``python -m
quad_env.eval.envelope.command_grid docs/results/command_grid/envelope.json``). Measured on the trot at 0.92 of the
standing height (``controllers.gaits.trot.TROT_HEIGHT_SHARE``, 2026-12-25): 171 of the 175 points held. The 4 that
fell are (1, 0.4, −0.8), (1, 0.4, −1), (−1, −0.4, −0.8) and (−1, −0.4, −1): |vx| = 1 m/s with |vy| = 0.4 m/s and
|yaw rate| ≥ 0.8 rad/s, where vy has the sign of −vx·yaw rate. Every held point tracked within 0.149 m/s and
0.007 rad/s.

At the standing height, before, 114 held. The 61 that fell were |vx| = 1 m/s with a turn or with |vy| = 0.4 m/s, and
|vx| = 0.8 m/s with |yaw rate| ≥ 0.8 rad/s where vy has the sign of −vx·yaw rate. There the stance legs reached their
straight knees and ANYmal B's 40 N·m limit before the QP failed.
"""

from __future__ import annotations

from controllers.gaits.commands import HeldGrid

TROT_COMMAND_GRID = HeldGrid(
    vx_mps=(-1.0, -0.8, -0.4, 0.0, 0.4, 0.8, 1.0), vy_mps=(-0.4, -0.3, 0.0, 0.3, 0.4),
    yaw_rate_radps=(-1.0, -0.8, 0.0, 0.8, 1.0),
    failed=frozenset({
        (-1, -0.4, -1), (-1, -0.4, -0.8), (1, 0.4, -1), (1, 0.4, -0.8),
    }),
    measured="ANYmal B, floor μ 1, 10 s on reset seeds 0-4: no fall, no lost control, velocity error < 0.15 m/s and "
             "yaw-rate error < 0.15 rad/s on every seed, the trot at 0.92 of the standing height "
             "(docs/results/command_grid/envelope.json)")
"""The trot's command grid as measured (the module docstring)."""
