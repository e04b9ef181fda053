"""Computation time (the paper's Table 1, claim E1): both controllers ticked on the same recorded walk.

The paper gives no numbers, only three comparisons: the proposed controller (one 12-variable QP) is
faster than the HQP (3 QPs in four stance, 4 with a swing leg); the HQP is slower even without its
first QP; and the HQP's QP solves alone cost about the P.C.'s whole tick, its extra cost being the
null-space projectors. Timed as ``quad-bench --controller`` does (alternating 25-tick chunks, so a
change of the machine's speed hits both), one pass over a 6 s walk. Timings are the only part of the
evaluation that differs between runs; this file is not part of the bit-for-bit determinism.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from controllers.wbc.registry import CONTROLLERS  # noqa: E402
from quad_env.eval.bench import bench_controller, machine_info  # noqa: E402
from quad_env.eval.experiments.common import Settings, savefig, write_json  # noqa: E402

PHASES = ("four_stance", "one_swing")
KEPT = ("tick_us_median", "tick_us_p90", "tick_us_p99", "qp_us_median", "qps_per_tick", "parts_us_median",
        "tick_us_median_without_qp1")


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """Time both controllers; write ``timing.json`` and ``timing.png`` (the tick split into its parts)."""
    res = bench_controller(repeats=1, seed=settings.seed)
    result: dict[str, Any] = {
        kind: {phase: {k: v for k, v in res[kind][phase].items() if k in KEPT} for phase in PHASES}
        for kind in CONTROLLERS
    }
    result.update(ratio_hqp_over_pc=res["ratio_hqp_over_pc"], table1=res["table1"], machine=machine_info(),
                  seed=settings.seed, method="median over one pass of a recorded 6 s static walk, P.C. and HQP "
                  "in alternating 25-tick chunks; parts are each part's own median")
    write_json(out, "timing", result)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    labels, labelled = [], set()
    colours = {"terms": "tab:blue", "algebra": "tab:orange", "rows": "tab:purple", "projections": "tab:red",
               "qp_solve": "tab:green", "QP1": "darkgreen", "QPs 2–4": "tab:green"}
    for i, (kind, phase) in enumerate((k, p) for k in CONTROLLERS for p in PHASES):
        parts = dict(result[kind][phase]["parts_us_median"])
        if "qp1" in parts:  # the HQP's first level apart from its lower ones
            parts["QP1"], parts["QPs 2–4"] = parts["qp1"], parts.pop("qp_solve") - parts["qp1"]
        bottom = 0.0
        for name, colour in colours.items():
            if name in parts:
                ax.bar(i, parts[name], bottom=bottom, color=colour, label=None if name in labelled else name)
                labelled.add(name)
                bottom += parts[name]
        ax.plot([i - 0.4, i + 0.4], [result[kind][phase]["tick_us_median"]] * 2, "k-", lw=1.5,
                label="tick median" if i == 0 else None)
        labels.append(f"{CONTROLLERS[kind].label}\n{phase.replace('_', ' ')}")
    ax.set_xticks(np.arange(len(labels)), labels)
    ax.set_ylabel("median time per control tick [µs] (the gap: glue)")
    ax.set_title("Computation time per tick (Table 1 layout; parts are their own medians)")
    ax.legend(fontsize=8)
    savefig(fig, out, "timing")
    return result


def summary(result: dict[str, Any]) -> str:
    """One line of ``quad-eval``'s output for a result of :func:`run`."""
    return "timing " + "  ".join(
        f"{phase.replace('_', ' ')}: P.C. {result['pc'][phase]['tick_us_median']:.0f} µs, HQP "
        f"{result['hqp'][phase]['tick_us_median']:.0f} µs ({result['ratio_hqp_over_pc'][phase]:.1f}×; without QP1 "
        f"{result['table1'][phase]['hqp_without_qp1_over_pc']:.1f}×)" for phase in ("four_stance", "one_swing"))
