"""Learning curve of a ``quad-train`` run: episode return and fall rate over training steps.

Reads the run's Monitor logs (``DIR/monitor/*/*.monitor.csv``, one file per env and session, with
the episode's final ``fell`` flag) and the EvalCallback's ``DIR/eval/evaluations.npz``; writes
``DIR/learning_curve.png`` and ``DIR/learning_curve.json``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from quad_env.outputs import write_json_atomic


def _monitor_rows(run_dir: Path) -> list[tuple]:
    """Every episode of the run's Monitor logs, ordered by wall time: (end time [s, epoch], return, length [steps],
    fell, the start step of its session, mean velocity error [m/s] or NaN, its log's t_start [s, epoch])."""
    rows = []
    for path in sorted((run_dir / "monitor").glob("*/*.monitor.csv")):
        session_start = int(path.parent.name)  # the step count at which this (resumed) session began
        with path.open() as f:
            header = json.loads(f.readline().lstrip("#"))
            for row in csv.DictReader(f):
                err = row.get("mean_velocity_error_mps")
                rows.append((header["t_start"] + float(row["t"]), float(row["r"]), int(row["l"]),
                             row.get("fell", "False") == "True", session_start, float(err) if err else np.nan,
                             header["t_start"]))
    rows.sort()
    return rows


def read_monitor(run_dir: Path) -> dict[str, np.ndarray]:
    """All training episodes of the run, ordered by wall time: return, length [steps], fell, end step, training wall
    time at its end [s] (sessions laid end to end: a pause between a run and its resumption is not counted), and its
    mean velocity error [m/s] (NaN where not logged)."""
    rows = _monitor_rows(run_dir)
    # Steps when each episode ended: sessions restart their count at their start step.
    ended: list[int] = []
    cum: dict[int, int] = {}
    for r in rows:
        cum[r[4]] = cum.get(r[4], r[4]) + r[2]
        ended.append(cum[r[4]])
    # A session resumed from a checkpoint before the point where the one before it stopped (a killed run continues
    # from its last checkpoint) discards what came after that checkpoint: those episodes are not part of the run.
    starts = sorted({r[4] for r in rows})
    next_start = dict(zip(starts[:-1], starts[1:], strict=True))
    kept = [i for i, r in enumerate(rows) if ended[i] <= next_start.get(r[4], ended[i])]
    rows, step = [rows[i] for i in kept], np.array([ended[i] for i in kept], dtype=float)
    if not rows:
        return {k: np.zeros(0) for k in ("return", "length", "fell", "step", "wall_s", "velocity_error")}
    ret = np.array([r[1] for r in rows])
    length = np.array([r[2] for r in rows])
    fell = np.array([r[3] for r in rows])
    # Wall time of training: within a session from its start; a resumed session continues from where the earlier
    # ones ended (the time between sessions, when nothing trained, is not counted).
    session_t0: dict[int, float] = {}
    for r in rows:
        session_t0[r[4]] = min(session_t0.get(r[4], r[6]), r[6])
    offset, wall_end = {}, 0.0
    for start in sorted(session_t0):
        offset[start] = wall_end
        wall_end += max(r[0] for r in rows if r[4] == start) - session_t0[start]
    wall = np.array([offset[r[4]] + r[0] - session_t0[r[4]] for r in rows])
    return {"return": ret, "length": length, "fell": fell, "step": step,
            "wall_s": wall, "velocity_error": np.array([r[5] for r in rows])}


def monitor_sessions(run_dir: Path, until_step: int) -> list[dict[str, Any]]:
    """The training sessions of a run before step ``until_step`` as its Monitor logs record them, for a run that
    never wrote ``run.json`` (it was killed): each session's start and end step (the next session's start, or
    ``until_step``) and its training time through its last episode that ended by then [s] (``wall_s`` = ``learn_s``,
    ``timing`` = "monitor"; the few seconds from that episode to the checkpoint are not seen)."""
    rows = _monitor_rows(run_dir)
    starts = sorted({r[4] for r in rows if r[4] < until_step})
    sessions = []
    for i, start in enumerate(starts):
        end = starts[i + 1] if i + 1 < len(starts) else until_step
        mine = [r for r in rows if r[4] == start]
        steps, last = start, None
        for r in mine:
            if steps + r[2] > end:
                break
            steps, last = steps + r[2], r[0]
        duration = 0.0 if last is None else last - min(r[6] for r in mine)
        sessions.append({"start_step": start, "end_step": end, "wall_s": duration, "learn_s": duration,
                         "timing": "monitor"})
    return sessions


def _rolling(x: np.ndarray, n: int) -> np.ndarray:
    if x.size == 0:
        return x
    c = np.cumsum(np.insert(x.astype(float), 0, 0.0))
    end = np.arange(1, x.size + 1)
    start = np.maximum(0, end - n)
    return (c[end] - c[start]) / (end - start)


def learning_curve(run_dir: Path, window: int = 50) -> dict[str, Any]:
    """Write ``learning_curve.png`` / ``.json`` for ``run_dir``; returns the JSON content."""

    matplotlib.use("Agg")

    ep = read_monitor(run_dir)
    result: dict[str, Any] = {
        "episodes": int(ep["return"].size),
        "window_episodes": window,
        "train_step": ep["step"].tolist(),
        "train_return_rolling": _rolling(ep["return"], window).tolist(),
        "train_fall_rate_rolling": _rolling(ep["fell"], window).tolist(),
    }
    steps, means = [], []
    for earlier in sorted((run_dir / "eval").glob("earlier_*.json")):  # evaluations of the sessions before a resume
        e = json.loads(earlier.read_text())
        steps += e["eval_step"]
        means += e["eval_mean_return"]
    evals = run_dir / "eval" / "evaluations.npz"
    if evals.exists():
        d = np.load(evals)
        steps += d["timesteps"].tolist()
        means += d["results"].mean(axis=1).tolist()
    if steps:
        order = sorted(dict(zip(steps, means, strict=True)).items())
        result["eval_step"] = [s for s, _ in order]
        result["eval_mean_return"] = [m for _, m in order]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    ax[0].plot(ep["step"], ep["return"], ".", alpha=0.2, ms=3, label="episode")
    ax[0].plot(ep["step"], result["train_return_rolling"], label=f"mean of {window}")
    if "eval_step" in result:
        ax[0].plot(result["eval_step"], result["eval_mean_return"], "o-", label="held-out eval")
    ax[0].set(xlabel="policy steps", ylabel="episode return")
    ax[0].legend(fontsize=8)
    ax[1].plot(ep["step"], result["train_fall_rate_rolling"])
    ax[1].set(xlabel="policy steps", ylabel=f"fall rate (last {window} episodes)", ylim=(-0.02, 1.02))
    fig.tight_layout()
    fig.savefig(run_dir / "learning_curve.png", dpi=110)
    plt.close(fig)
    write_json_atomic(run_dir / "learning_curve.json", result)
    return result
