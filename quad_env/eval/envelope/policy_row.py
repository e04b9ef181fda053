"""A trained residual policy as a row of the envelope (``quad-eval --experiment envelope --policy DIR``).

The policy's rollout is ``AnymalResidual-v0`` (its run's gait and task) reset into the rollout's world with the reset
options ``scenario``, ``command`` (held, beyond the gait's envelope where swept), ``controller_mu`` and
``compensation_on_s``: the same MuJoCo world, reset seed, controller, gait and command as the P.C. row of that gait
(at zero action the two are the same simulation, bit for bit, ``tests/test_envelope_policy.py``). The policy acts at
50 Hz, deterministically (the mean action), on observations normalised with its run's VecNormalize statistics; a
rollout falls as the env's episodes do (the torso's thresholds, or 40 consecutive QP fallbacks: ``lost_control``).

Loading the policy (:mod:`quad_env.eval.policy_io`) needs the ``train`` extra (stable-baselines3, torch), imported lazily.
"""

from __future__ import annotations

import functools
import hashlib
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from controllers.gaits.registry import DEFAULT_GAIT, gait_entry
from quad_env.envs.residual_env import AnymalResidualEnv
from quad_env.eval.policy_io import load_policy
from quad_env.odometry import ODOMETRY_FROM_S, Odometer

RESIDUAL_ENV_ID = "quad_env/AnymalResidual-v0"


@functools.lru_cache(maxsize=16)
def _run_json(policy_dir: str) -> dict[str, Any]:
    d = Path(policy_dir)
    for name in ("run.json", "model.zip", "vecnormalize.pkl"):
        if not (d / name).is_file():
            raise ValueError(f"{d / name} is missing: an envelope policy row takes a quad-train run folder (run.json, "
                             "model.zip, vecnormalize.pkl)")
    run = json.loads((d / "run.json").read_text())
    if run.get("env_id", RESIDUAL_ENV_ID) != RESIDUAL_ENV_ID:
        raise ValueError(f"{d}: envelope policy rows take residual policies ({RESIDUAL_ENV_ID}); this run trained "
                         f"{run['env_id']}, which has no controller to hand the envelope's worlds to")
    return run


def policy_gait(policy_dir: str) -> str:
    """The gait under the residual policy of ``policy_dir`` (its run's ``gait``, the residual env's default if none)."""
    return _run_json(str(policy_dir)).get("env_kwargs", {}).get("gait", DEFAULT_GAIT)


def policy_digest(policy_dir: str) -> str:
    """SHA-256 (first 16 hex digits) of the policy's model.zip and vecnormalize.pkl."""
    _run_json(str(policy_dir))
    h = hashlib.sha256()
    for name in ("model.zip", "vecnormalize.pkl"):
        h.update((Path(policy_dir) / name).read_bytes())
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=4)
def _policy(policy_dir: str, digest: str):
    """The deterministic policy obs → action of the run (one per process and digest)."""
    import torch


    torch.set_num_threads(1)  # one core per rollout worker
    return load_policy(Path(policy_dir), _run_json(policy_dir).get("algo", "ppo"))


def check_policy_row(policy_dir: str) -> None:
    """Load the policy of ``policy_dir`` and let it act on one observation of its run's env: ``ValueError`` naming the
    folder for a file that is missing, truncated or of another run, before a sweep starts (a rollout that raises is an
    error of the sweep, never a fall)."""
    run = _run_json(str(policy_dir))
    env = AnymalResidualEnv(task=run["task"], gait=policy_gait(policy_dir))
    try:
        obs, _ = env.reset(seed=0)
        action = _policy(str(policy_dir), policy_digest(policy_dir))(obs)
    except ValueError as exc:
        raise ValueError(f"envelope row policy:{policy_dir}: {exc}") from exc
    finally:
        env.close()
    if np.shape(action) != env.action_space.shape:
        raise ValueError(f"envelope row policy:{policy_dir}: the policy acts with {np.shape(action)} entries, its env "
                         f"takes {env.action_space.shape}")


def run_policy_rollout(spec, scenario, policy_dir: str, compensation_on_s: float) -> dict[str, Any]:
    """:func:`quad_env.eval.envelope.rollout.run_rollout` for a ``policy:DIR`` row (``policy_dir``; compensation (29)
    sampling F̂0 at ``compensation_on_s`` [s] where the spec asks for it): the same result keys."""
    run = _run_json(policy_dir)
    policy = _policy(policy_dir, spec.policy_digest)
    entry = gait_entry(policy_gait(policy_dir))
    command = spec.command or entry.nominal_command
    env = AnymalResidualEnv(task=run["task"], gait=entry.name)
    options: dict[str, Any] = {"scenario": scenario, "command": command if entry.command_axes == 3 else command[0],
                               "beyond_envelope": True, "controller_mu": spec.controller_mu}
    if spec.compensated:
        options["compensation_on_s"] = compensation_on_s
    t_start = time.perf_counter()
    obs, _ = env.reset(seed=spec.seed, options=options)
    policy_dt = env.ticks_per_step * scenario.control_dt_s
    n = int(round(spec.duration_s / policy_dt))
    odometer = Odometer(start=min(int(round(ODOMETRY_FROM_S / policy_dt)), n // 2))
    sim = env.torque_env.sim
    fell_at, diverged, error, lost = None, False, None, False
    longest = 0
    for k in range(n):
        action = policy(obs)  # a policy that cannot act on its env's observation is an error, never a fall
        try:
            obs, _, terminated, truncated, info = env.step(action)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:  # the controller gave up: a fall
            fell_at, error = float(sim.time), f"{type(exc).__name__}: {exc}"
            break
        state = env.torque_env.robot_state()
        odometer.update(k, state.t, state.q)
        longest = max(longest, info["consecutive_qp_failures"])
        if terminated or truncated:
            fell_at = float(sim.time) if terminated else None
            lost = bool(info["lost_control"])
            diverged = bool(info["diverged"])
            break
    failures = int(env.controller.qp_failures)
    env.close()
    return {"fell": fell_at is not None or diverged, "fall_time_s": fell_at, "diverged": diverged, "error": error,
            "lost_control": lost, "longest_qp_failure_run": longest,
            "velocity": odometer.mean_velocity(), "qp_failures": failures,
            "wall_s": time.perf_counter() - t_start}
