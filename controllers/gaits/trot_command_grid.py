"""The trot's measured command grid (:class:`controllers.gaits.commands.HeldGrid`): which (vx, vy, yaw rate) held.

Measured with ``quad-eval --experiment envelope --limits command_grid --rows pc_trot`` (ANYmal B, the P.C. with
``trot_controller_config``'s gains, flat floor μ 1, the controller told 0.5; 10 s from a standing reset on reset seeds
0–4; a point held when on every seed there was no fall and no lost control (40 consecutive QP fallbacks), a velocity
error ‖v̄_xy − v_cmd‖ below 0.15 m/s and a yaw-rate error below 0.15 rad/s, means from 1.5 s in the heading frame of
each instant). The evidence, every point's result per seed: ``docs/results/command_grid/envelope.json``
(``tests/test_command_grid.py`` holds this table to it; regenerate it with ``python -m
quad_env.eval.envelope.command_grid docs/results/command_grid/envelope.json``). 114 of the 175 points held. Each of
the 61 others fell on at least one seed (of their 305 runs 278 fell, 250 of them once the QP had failed 40 ticks in a
row; 6 stood but missed the tracking): |vx| = 1 m/s with a turn (all but (1, 0, −0.8)) or with |vy| = 0.4 m/s, and
|vx| = 0.8 m/s with |yaw rate| ≥ 0.8 rad/s where vy is not zero and has the sign of −vx·yaw rate (e.g.
(0.8, −0.3, 0.8) fails, (0.8, 0.3, 0.8) holds), and two points at 0.4 m/s, 0.4 m/s sideways and 1 rad/s. In the run
traced, (0.8, 0.3, −0.8) on seed 1, the torques sat at ANYmal B's 40 N·m limit through the stance before the QP
failed, the torso rose 3 cm above its reference and rolled 16°.
"""

from __future__ import annotations

from controllers.gaits.commands import HeldGrid

TROT_COMMAND_GRID = HeldGrid(
    vx_mps=(-1.0, -0.8, -0.4, 0.0, 0.4, 0.8, 1.0), vy_mps=(-0.4, -0.3, 0.0, 0.3, 0.4),
    yaw_rate_radps=(-1.0, -0.8, 0.0, 0.8, 1.0),
    failed=frozenset({
        (-1, -0.4, -1), (-1, -0.4, -0.8), (-1, -0.4, 0), (-1, -0.4, 0.8), (-1, -0.4, 1), (-1, -0.3, -1),
        (-1, -0.3, -0.8), (-1, -0.3, 0.8), (-1, -0.3, 1), (-1, 0, -1), (-1, 0, -0.8), (-1, 0, 0.8), (-1, 0, 1),
        (-1, 0.3, -1), (-1, 0.3, -0.8), (-1, 0.3, 0.8), (-1, 0.3, 1), (-1, 0.4, -1), (-1, 0.4, -0.8), (-1, 0.4, 0),
        (-1, 0.4, 0.8), (-1, 0.4, 1), (-0.8, -0.4, -1), (-0.8, -0.4, -0.8), (-0.8, -0.3, -1), (-0.8, -0.3, -0.8),
        (-0.8, 0.3, 0.8), (-0.8, 0.3, 1), (-0.8, 0.4, 0.8), (-0.8, 0.4, 1), (-0.4, -0.4, -1), (0.4, 0.4, -1),
        (0.8, -0.4, 0.8), (0.8, -0.4, 1), (0.8, -0.3, 0.8), (0.8, -0.3, 1), (0.8, 0.3, -1), (0.8, 0.3, -0.8),
        (0.8, 0.4, -1), (0.8, 0.4, -0.8), (1, -0.4, -1), (1, -0.4, -0.8), (1, -0.4, 0), (1, -0.4, 0.8), (1, -0.4, 1),
        (1, -0.3, -1), (1, -0.3, -0.8), (1, -0.3, 0.8), (1, -0.3, 1), (1, 0, -1), (1, 0, 0.8), (1, 0, 1), (1, 0.3, -1),
        (1, 0.3, -0.8), (1, 0.3, 0.8), (1, 0.3, 1), (1, 0.4, -1), (1, 0.4, -0.8), (1, 0.4, 0), (1, 0.4, 0.8),
        (1, 0.4, 1),
    }),
    measured="ANYmal B, floor μ 1, 10 s on reset seeds 0-4: no fall, no lost control, velocity error < 0.15 m/s and "
             "yaw-rate error < 0.15 rad/s on every seed (docs/results/command_grid/envelope.json)")
"""The trot's command grid as measured (the module docstring)."""
