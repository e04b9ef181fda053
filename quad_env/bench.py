"""``quad-bench``: throughput of the simulation and the controllers, as ratios within one process.

Timings on shared machines are noisy, so every section also reports a baseline measured in the same
run (raw ``mj_step`` for the env) and the ratio to it. Results go to ``DIR/bench.json``; sections
already in that file from an earlier call are kept.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np


def _rate(fn, seconds: float, batch: int) -> float:
    """Calls of ``fn`` per second, measured over at least ``seconds`` (after one warm-up batch)."""
    for _ in range(batch):
        fn()
    n, t0 = 0, time.perf_counter()
    while True:
        for _ in range(batch):
            fn()
        n += batch
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return n / elapsed


def bench_env(seconds: float = 3.0) -> dict[str, float]:
    """``AnymalTorque-v0`` steps per second (zero action, flat floor) and raw ``mj_step`` per second."""
    import gymnasium as gym

    import quad_env  # noqa: F401

    env = gym.make("quad_env/AnymalTorque-v0")
    env.reset(seed=0)
    zero = np.zeros(12, dtype=np.float32)

    def env_step() -> None:
        _, _, terminated, truncated, _ = env.step(zero)
        if terminated or truncated:
            env.reset()

    torque_rate = _rate(env_step, seconds, 50)
    sim = env.unwrapped.sim
    model, data = sim.model, mujoco.MjData(sim.model)
    data.qpos[:] = sim.nominal_qpos
    mj_rate = _rate(lambda: mujoco.mj_step(model, data), seconds, 200)
    substeps = sim.scenario.substeps
    return {
        "torque_env_steps_per_s": torque_rate,
        "mj_step_per_s": mj_rate,
        "substeps_per_env_step": substeps,
        "env_overhead_ratio": (mj_rate / substeps) / torque_rate,
    }


def _machine() -> dict[str, Any]:
    return {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "mujoco": mujoco.__version__}


def write_section(out: Path, name: str, values: dict[str, Any]) -> Path:
    """Merge ``values`` as section ``name`` into ``out/bench.json``."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "bench.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data[name] = values
    data["machine"] = _machine()
    path.write_text(json.dumps(data, indent=2, sort_keys=True))
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="quad-bench",
        description="Measure simulation and controller throughput; write DIR/bench.json. Each section "
        "reports a baseline measured in the same process, so read the ratios, not the absolute numbers.",
    )
    parser.add_argument("--env", action="store_true", help="AnymalTorque-v0 steps/s against raw mj_step/s")
    parser.add_argument("--out", type=Path, default=Path("results/bench"), help="output folder (default %(default)s)")
    parser.add_argument("--seconds", type=float, default=3.0, help="measuring time per item [s] (default %(default)s)")
    args = parser.parse_args(argv)
    if not args.env:
        parser.error("choose at least one section: --env")
    if not args.seconds > 0:
        parser.error(f"--seconds must be > 0, got {args.seconds}")
    if args.env:
        env = bench_env(args.seconds)
        path = write_section(args.out, "env", env)
        print(f"env.torque_env_steps_per_s = {env['torque_env_steps_per_s']:10.1f}   (one 400 Hz tick each)")
        print(f"env.mj_step_per_s          = {env['mj_step_per_s']:10.1f}   (0.5 ms physics steps, same model)")
        print(f"env_overhead_ratio         = {env['env_overhead_ratio']:10.2f}   (env tick time / {env['substeps_per_env_step']} mj_steps)")
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
