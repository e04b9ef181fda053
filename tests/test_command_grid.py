"""The measured command grid: which commands the trot holds, how a point is judged, the set the gait accepts from it,
and the velocity a turning command is measured by."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from controllers.gaits.commands import CommandEnvelope, HeldGrid
from controllers.gaits.trot import TROT_ENVELOPE, TrotConfig
from controllers.gaits.trot_command_grid import TROT_COMMAND_GRID
from quad_env.eval.envelope.command_grid import GRIDS, accepted_box, grid_points, grid_specs, judge
from quad_env.eval.envelope.rollout import RolloutSpec
from quad_env.odometry import Odometer

SHIPPED = Path(__file__).resolve().parents[1] / "docs" / "results" / "command_grid" / "envelope.json"


def _small_grid(failed=()):
    return HeldGrid(vx_mps=(-1.0, 0.0, 1.0), vy_mps=(-0.5, 0.0, 0.5), yaw_rate_radps=(-1.0, 0.0, 1.0),
                    failed=frozenset(failed), measured="a test")


def test_a_command_is_held_only_where_every_corner_of_its_grid_cell_held():
    grid = _small_grid(failed={(1.0, 0.5, 1.0)})
    assert grid.contains(0.9, 0.4, -0.9)  # a cell without the failed corner
    assert not grid.contains(0.1, 0.1, 0.1)  # its cell has (1, 0.5, 1) as a corner
    assert grid.contains(0.5, 0.0, 0.5)  # on a grid value of vy: the cell's face at vy = 0 only
    assert not grid.contains(1.01, 0.0, 0.0) and not grid.contains(0.0, -0.6, 0.0)  # outside the grid


def test_a_grid_with_unsorted_axes_or_failed_points_off_the_grid_is_refused():
    with pytest.raises(ValueError, match="increasing"):
        HeldGrid(vx_mps=(1.0, 0.0), vy_mps=(0.0, 1.0), yaw_rate_radps=(0.0, 1.0), failed=frozenset(), measured="")
    with pytest.raises(ValueError, match=r"not grid points"):
        _small_grid(failed={(0.3, 0.0, 0.0)})


def test_the_envelope_accepts_the_diamond_and_the_held_cells_and_names_both_when_it_refuses():
    env = CommandEnvelope(1.0, 1.0, 0.5, 1.0, "diamond", grid=_small_grid(failed={(1.0, 0.5, 1.0)}))
    assert env.contains(0.5, 0.25, 0.0)  # the diamond's edge
    assert env.contains(0.9, -0.4, 0.9)  # far outside the diamond, in a held cell
    with pytest.raises(ValueError, match=r"outside the trot's measured envelope.*cell of the 3 x 3 x 3 command grid"):
        env.check("trot", 0.9, 0.4, 0.9)


def test_the_trot_accepts_combined_commands_its_grid_held_and_refuses_those_that_fell():
    TrotConfig(vx_mps=0.8, vy_mps=0.0, yaw_rate_radps=0.4)  # the diamond alone refused it; its cell's corners held
    TrotConfig(vx_mps=0.8, vy_mps=0.3, yaw_rate_radps=0.8)
    TrotConfig(vx_mps=0.8, vy_mps=-0.3, yaw_rate_radps=0.8)  # fell at the standing height; held at the trot's height
    TrotConfig(vx_mps=0.9, vy_mps=0.35, yaw_rate_radps=0.5)  # in the cell (0.8…1, 0.3…0.4, 0…0.8): its corners held
    with pytest.raises(ValueError, match="outside the trot's measured envelope"):
        TrotConfig(vx_mps=0.9, vy_mps=0.35, yaw_rate_radps=-0.9)  # a corner of its cell, (1, 0.4, -1), fell
    for c in TROT_ENVELOPE.corners() + TROT_ENVELOPE.edge_midpoints():  # the diamond stays accepted
        assert TROT_ENVELOPE.contains(*c)


def test_every_grid_point_inside_the_diamond_held():
    g = TROT_COMMAND_GRID
    inside = [(x, y, w) for x in g.vx_mps for y in g.vy_mps for w in g.yaw_rate_radps
              if TROT_ENVELOPE.share(x, y, w) <= 1.0 + 1e-9]
    assert len(inside) > 10 and not set(inside) & g.failed


def test_the_trots_grid_table_is_the_shipped_measurement():
    """controllers/gaits/trot_command_grid.py's failed points are those of docs/results/command_grid/envelope.json's
    pc_trot row, and its axes the grid's."""
    rows = {r["row"]: r for r in json.loads(SHIPPED.read_text())["rows"]}
    grid = rows["pc_trot"]["command_grid"]
    failed = {tuple(p["command"]) for p in grid["points"] if not p["held"]}
    assert failed == set(TROT_COMMAND_GRID.failed)
    assert grid["total"] == len(TROT_COMMAND_GRID.vx_mps) * len(TROT_COMMAND_GRID.vy_mps) * len(
        TROT_COMMAND_GRID.yaw_rate_radps)
    assert tuple(GRIDS["trot"]["vx_mps"]) == TROT_COMMAND_GRID.vx_mps
    assert tuple(GRIDS["trot"]["yaw_rate_radps"]) == TROT_COMMAND_GRID.yaw_rate_radps


def test_on_a_circle_the_heading_frame_velocity_is_the_command_and_the_chord_is_not():
    """A torso driving a circle of radius 1 m at 0.8 m/s, facing along the path (vx 0.8, yaw rate 0.8), sampled at
    400 Hz for 10 s: the mean velocity in the heading frame of each instant is (0.8, 0, 0.8) within 1e-4; the chord
    over more than a full turn is nowhere near it."""
    odo = Odometer(0)
    w, r = 0.8, 1.0
    for k, t in enumerate(np.arange(0.0, 10.0 + 1e-9, 1 / 400)):
        yaw = w * t
        q = np.zeros(7)
        q[0], q[1] = r * math.sin(yaw), r * (1 - math.cos(yaw))
        q[3:7] = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        odo.update(k, float(t), q)
    np.testing.assert_allclose(odo.mean_heading_velocity(), [0.8, 0.0, 0.8], atol=1e-3)
    assert abs(odo.mean_velocity()[0] - 0.8) > 0.5


def test_a_point_holds_only_without_a_fall_and_within_both_tracking_errors():
    base = {"fell": False, "lost_control": False, "fall_time_s": None, "qp_failures": 0}
    assert judge((0.5, 0.0, 0.5), {**base, "heading_velocity": [0.4, 0.05, 0.45]})["held"]
    assert not judge((0.5, 0.0, 0.5), {**base, "heading_velocity": [0.3, 0.0, 0.5]})["held"]  # 0.2 m/s short
    assert not judge((0.5, 0.0, 0.5), {**base, "heading_velocity": [0.5, 0.0, 0.3]})["held"]  # 0.2 rad/s short
    assert not judge((0.5, 0.0, 0.5), {**base, "fell": True, "heading_velocity": [0.5, 0.0, 0.5]})["held"]


def test_the_accepted_box_is_the_largest_one_around_zero_whose_every_point_held_on_every_seed():
    specs = grid_specs("pc_trot", seeds=(0, 1))
    assert len(specs) == 2 * 7 * 5 * 5 and all(s.grid for s in specs)

    def result(spec):
        vx, vy, w = spec.command or (0.0, 0.0, 0.0)
        fell = abs(vx) > 0.8 or (abs(vy) > 0.3 and spec.seed == 1)  # |vy| 0.4 fails on one seed only
        return {"fell": fell, "lost_control": False, "fall_time_s": None, "qp_failures": 0,
                "heading_velocity": [vx, vy, w]}

    points = grid_points(specs, {s.key: result(s) for s in specs})
    assert len(points) == 175 and sum(p["held"] for p in points) == 5 * 3 * 5
    assert accepted_box("trot", points) == {"vx_mps": [-0.8, 0.8], "vy_mps": [-0.3, 0.3],
                                            "yaw_rate_radps": [-1.0, 1.0]}


def test_a_grid_rollout_has_its_own_key_and_the_sweeps_other_keys_are_unchanged():
    plain = RolloutSpec("pc_trot", command=(0.4, 0.0, 0.0))
    assert "grid" not in plain.key
    grid = RolloutSpec("pc_trot", command=(0.4, 0.0, 0.0), grid=True)
    assert grid.key != plain.key and RolloutSpec.from_key(grid.key) == grid


def _outermost_held_points(grid: HeldGrid) -> list[tuple[float, float, float]]:
    """The held grid points no other held point of the same signs lies beyond on every axis (the accepted set's
    outermost corners, in each octant)."""
    import itertools

    held = [c for c in itertools.product(grid.vx_mps, grid.vy_mps, grid.yaw_rate_radps) if c not in grid.failed]

    def beyond(q, p):
        return q != p and all(qi * pi >= 0 and abs(qi) >= abs(pi) for pi, qi in zip(p, q, strict=True)) and all(
            pi == 0 or qi != 0 for pi, qi in zip(p, q, strict=True))

    return [p for p in held if not any(beyond(q, p) for q in held)]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [5, 6])
def test_the_trot_holds_the_outermost_corners_of_its_accepted_commands_on_seeds_the_grid_never_used(seed):
    """Each outermost held point of the trot's grid (measured on seeds 0–4), 10 s on an unseen reset seed: no fall,
    velocity error < 0.15 m/s, yaw-rate error < 0.15 rad/s."""
    from quad_env.eval.envelope.rollout import run_rollout

    corners = _outermost_held_points(TROT_COMMAND_GRID)
    assert len(corners) >= 8
    missed = {}
    for c in corners:
        r = judge(c, run_rollout(RolloutSpec("pc_trot", seed=seed, command=c, grid=True)))
        if not r["held"]:
            missed[c] = (r["fell"], round(r["velocity_error_mps"], 3), round(r["yaw_rate_error_radps"], 3))
    assert not missed, f"outermost accepted commands that did not hold on seed {seed}: {missed}"
