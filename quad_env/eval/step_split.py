"""Where a residual-trot step's time goes, measured inside the running env (``quad-bench --env``).

``residual_trot_step_over_physics`` divides the env's step time by raw ``mj_step`` timed alone in a loop, where MuJoCo
has the caches to itself. This module times the same step's parts in place: each part is wrapped by a
``time.perf_counter`` pair while the env runs (zero action, the learning task), so the physics share is the physics as
the env actually runs it, between the controller's and the gait's calls. The parts:

- ``mj_step``: every ``mujoco.mj_step`` call (two substeps a tick), or on a height field every call of its physics
  step (:func:`quad_env.sim.hfield_contacts.step_merging_sphere_contacts`: MuJoCo's stages with one contact per foot
  sphere, where ``mj_step`` is not called);
- ``controller_terms`` / ``controller_algebra`` / ``controller_qp``: the controller's own split of its tick
  (:attr:`controllers.wbc.pc.ControlOutput.timings_us`: dynamics terms, the compiled tick algebra, the QP);
  ``controller_glue``: the rest of ``compute`` (its checks, the disturbance estimate, the output tuple);
- ``gait_reference``: the trot's reference (its compiled plane kernel and the foot positions it reads);
- ``robot_state``: MuJoCo's state in the controller's conventions;
- ``simulation_glue``: the rest of ``apply_torques`` (the float32 action, the torque map, the divergence checks);
- ``contact_reads``: the measured contact forces and foot velocities the safety figures read every tick;
- ``env_rest``: everything else of the step (the action table, the per-step statistics, reward, observation, the
  loop's own lines, and the wrappers' ~0.3 µs a call).

The parts sum to the step time by construction (``env_rest`` is the remainder). The wrappers cost time too (two clock
reads and a closure call each, a few µs a tick in all), so the step's ratio to its physics comes from a pass before the
split in which only ``mj_step`` is timed.
"""

from __future__ import annotations

import time
from collections import defaultdict
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import quad_env  # noqa: F401  (registers the envs)
from quad_env.sim import simulation

_PHYSICS = ((mujoco, "mj_step"), (simulation, "step_merging_sphere_contacts"))
"""The physics calls the split times as ``mj_step``: MuJoCo's step, and on a height field the simulation's own."""


def _time_physics(acc: dict[str, float]) -> list:
    """Wrap every :data:`_PHYSICS` call to add its time to ``acc["mj_step"]``; returns what :func:`_untime_physics`
    restores."""
    saved = [(owner, name, getattr(owner, name)) for owner, name in _PHYSICS]
    for owner, name, f in saved:
        setattr(owner, name, _timed(acc, "mj_step", f))
    return saved


def _untime_physics(saved: list) -> None:
    for owner, name, f in saved:
        setattr(owner, name, f)

PARTS = ("mj_step", "controller_terms", "controller_algebra", "controller_qp", "controller_glue", "gait_reference",
         "robot_state", "simulation_glue", "contact_reads", "env_rest")
"""The parts of :func:`residual_trot_step_split`, in its output's order."""


def _timed(acc: dict[str, float], key: str, f):
    """``f`` with its wall time added to ``acc[key]`` [s] and its calls to ``acc[key + "_calls"]`` on every call."""
    clock = time.perf_counter
    calls = key + "_calls"

    def wrapped(*args, **kwargs):
        t = clock()
        try:
            return f(*args, **kwargs)
        finally:
            acc[key] += clock() - t
            acc[calls] += 1
    return wrapped


def residual_trot_step_split(seconds: float = 3.0, task: str = "velocity", seed: int = 0,
                             action_std: float = 0.0) -> dict[str, Any]:
    """Per-tick time of each part of a zero-action ``AnymalResidual-v0(gait="trot", task=task)`` step [µs], measured
    in place for about ``seconds`` of stepping after 50 warm-up steps (see the module docstring), and the same
    episode's step with only ``mj_step`` timed. ``action_std`` > 0:
    actions drawn from N(0, action_std²) per entry (seeded by ``seed``, clipped to [-1, 1]) instead of zero, the cost
    of a PPO policy's exploring steps (its initial std e^-1 = 0.37: 10-30 % more a tick, measured on velocity_hard).

    Returns ``{"parts_us_per_tick": {part: µs}, "tick_us": total µs per tick, "physics_share": mj_step / total,
    "step_over_in_situ_physics_split": total / mj_step of this split, "mj_step_calls_per_tick": 1 when each tick's
    substeps run as one ``mj_step(nstep)``, "steps": n, "ticks": n}`` and, from a pass before the split with only
    ``mj_step`` timed (:func:`_lean_pass`, its figures under ``"lean_pass"``), ``"step_over_in_situ_physics"``: the step
    as users run it over its physics. The split's own wrappers make its ratio a few per cent higher.
    ``mujoco.mj_step`` (and the height field's step) are restored afterwards.
    """


    env = gym.make("quad_env/AnymalResidual-v0", gait="trot", task=task)
    u = env.unwrapped
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    rng = [np.random.default_rng(seed)]
    low, high = env.action_space.low, env.action_space.high

    def action() -> np.ndarray:
        if action_std <= 0.0:
            return zero
        return np.clip(rng[0].normal(0.0, action_std, zero.shape), low, high).astype(np.float32)

    def start() -> None:
        """The same episode from its start for both passes: reset with ``seed``, then 50 warm-up steps."""
        u.reset(seed=seed)
        rng[0] = np.random.default_rng(seed)
        for _ in range(50):
            _, _, terminated, truncated, _ = u.step(action())
            if terminated or truncated:
                u.reset()

    start()
    lean = _lean_pass(u, action, seconds)  # the step as users run it, only mj_step timed
    start()  # the split steps through the same states
    acc: dict[str, float] = defaultdict(float)
    controller = u.controller
    compute = controller.compute

    def compute_split(state, reference):
        t = time.perf_counter()
        out = compute(state, reference)
        acc["controller"] += time.perf_counter() - t
        parts = out.timings_us
        acc["controller_terms"] += 1e-6 * parts["terms"]
        acc["controller_algebra"] += 1e-6 * parts["algebra"]
        acc["controller_qp"] += 1e-6 * parts["qp_solve"]
        return out

    def patch() -> list[tuple[Any, str]]:
        """Wrap the parts' methods as instance attributes (they shadow the methods for this env only). A reset
        builds a new gait and control loop, so this runs again after each one."""
        loop, torque_env = u._loop, u.torque_env
        sim = torque_env.sim
        patches = [(controller, "compute", compute_split),
                   (loop.gait, "reference", _timed(acc, "gait_reference", loop.gait.reference)),
                   (loop.source, "robot_state", _timed(acc, "robot_state", type(loop.source).robot_state.__get__(loop.source))),
                   (torque_env, "apply_torques", _timed(acc, "apply_torques", type(torque_env).apply_torques.__get__(torque_env))),
                   (sim, "foot_reads_into", _timed(acc, "contact_reads", type(sim).foot_reads_into.__get__(sim)))]
        for obj, name, f in patches:
            setattr(obj, name, f)
        u._episode.apply = torque_env.apply_torques  # the episode holds the method it steps the physics with
        return [(obj, name) for obj, name, _ in patches]

    def unpatch(patched: list[tuple[Any, str]]) -> None:
        for obj, name in patched:
            if name in vars(obj):
                delattr(obj, name)
        u._episode.apply = u.torque_env.apply_torques

    patched = [patch()]

    def reset() -> None:  # not timed: the split counts steps only, so the reset's calls are dropped
        saved = dict(acc)
        unpatch(patched[0])
        u.reset()
        patched[0] = patch()
        acc.clear()
        acc.update(saved)

    physics = _time_physics(acc)
    try:
        steps, ticks, total = _timed_steps(u, action, seconds, reset)
    finally:
        _untime_physics(physics)
        unpatch(patched[0])
        env.close()
    parts = {
        "mj_step": acc["mj_step"],
        "controller_terms": acc["controller_terms"],
        "controller_algebra": acc["controller_algebra"],
        "controller_qp": acc["controller_qp"],
        "controller_glue": acc["controller"] - acc["controller_terms"] - acc["controller_algebra"] - acc["controller_qp"],
        "gait_reference": acc["gait_reference"],
        "robot_state": acc["robot_state"],
        "simulation_glue": acc["apply_torques"] - acc["mj_step"],
        "contact_reads": acc["contact_reads"],
    }
    parts["env_rest"] = total - sum(parts.values())
    per_tick = {k: 1e6 * parts[k] / ticks for k in PARTS}
    return {"task": task, "steps": steps, "ticks": ticks, "tick_us": 1e6 * total / ticks,
            "parts_us_per_tick": per_tick, "mj_step_calls_per_tick": acc["mj_step_calls"] / ticks,
            "physics_share": parts["mj_step"] / total,
            "step_over_in_situ_physics": lean["tick_us"] / lean["mj_step_us_per_tick"],
            "step_over_in_situ_physics_split": total / parts["mj_step"],
            "lean_pass": lean}


def _timed_steps(u, action, seconds: float, reset) -> tuple[int, int, float]:
    """Step the unwrapped env ``u`` with ``action()`` until about ``seconds`` of steps are timed (at least 20 steps):
    (steps, controller ticks, their time [s]). ``reset()`` runs, untimed, after an episode ends; resets dominating
    (10 × ``seconds`` + 30 s of wall time) end the run early."""
    steps = ticks = 0
    total = 0.0
    t0 = time.perf_counter()
    while total < seconds or steps < 20:
        controller = u.controller
        ticks0 = controller.ticks
        a = action()
        t = time.perf_counter()
        _, _, terminated, truncated, _ = u.step(a)
        total += time.perf_counter() - t
        steps += 1
        ticks += controller.ticks - ticks0
        if terminated or truncated:
            reset()
        if time.perf_counter() - t0 > 10 * seconds + 30:
            break
    return steps, ticks, total


def _lean_pass(u, action, seconds: float) -> dict[str, float]:
    """Step ``u`` (an unwrapped residual-trot env, reset) for about ``seconds`` with only ``mujoco.mj_step`` timed:
    the step's time per tick and its physics' time per tick [µs], without the split's wrappers (their timers and
    calls cost a few µs a tick, counted in the split's ``env_rest`` and the parts they wrap). Episodes that end are
    reset untimed."""
    acc: dict[str, float] = defaultdict(float)
    physics = _time_physics(acc)
    try:
        steps, ticks, total = _timed_steps(u, action, seconds, u.reset)  # a reset runs mj_forward, no mj_step
    finally:
        _untime_physics(physics)
    return {"steps": steps, "ticks": ticks, "tick_us": 1e6 * total / ticks, "mj_step_us_per_tick": 1e6 * acc["mj_step"] / ticks}
