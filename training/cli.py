"""The training commands: ``python -m training.cli {train,evaluate} ...`` (or the installed scripts).

* ``train`` (``quad-train``): train a residual policy over the analytic controller (``training.train``);
* ``evaluate`` (``quad-policy-eval``; ``quad-eval --policy DIR`` calls it): a trained policy against the
  zero-action baseline (the analytic controller) on held-out seeds; writes ``policy_eval.json`` and a plot.

``quad_env`` imports nothing from here: ``quad-eval --policy`` runs this module as a separate process.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

COMMANDS = {
    "train": "train a residual policy (PPO or SAC) over the impedance + QP controller; see `train --help`",
    "evaluate": "evaluate a trained policy against the analytic controller on held-out seeds; see `evaluate --help`",
}


def evaluate_parser(prog: str = "quad-policy-eval") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog, description="Evaluate a trained residual policy (a quad-train run folder) against the analytic "
        "controller (zero action) on the same held-out seeds; writes DIR/policy_eval.json and policy_eval.png.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--policy", type=Path, required=True, help="the run folder (model.zip, vecnormalize.pkl, run.json)")
    p.add_argument("--task", default="hard", help="task of the residual env (quad_env.tasks)")
    p.add_argument("--episodes", type=int, default=20, help="held-out episodes")
    p.add_argument("--out", type=Path, default=Path("results/eval"), help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def evaluate_main(argv: list[str] | None = None, prog: str = "quad-policy-eval") -> int:
    """``quad-policy-eval``: prints the policy's and the baseline's figures and the success-rate difference."""
    args = evaluate_parser(prog).parse_args(argv)
    from training.evaluate import evaluate

    try:
        r = evaluate(args.policy, args.task, args.episodes, args.out, progress=not args.no_progress)
    except (ValueError, FileNotFoundError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    for name in ("policy", "baseline"):
        x = r[name]
        print(f"{name:9} success={x['success_rate']:.2f} return={x['mean_return']:.1f} progress={x['mean_progress_m']:.2f} m "
              f"falls={x['falls']} slip={x['mean_slip_distance_m']:.3f} m qp_failures={x['qp_failures']}")
    lo, hi = r["success_rate_difference_ci95"]
    print(f"success-rate difference {r['success_rate_difference']:+.2f} (95 % CI {lo:+.2f} … {hi:+.2f}); "
          f"wrote {args.out}/policy_eval.json")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(
        prog="python -m training.cli", description="Training commands of anymal-impedance-gym.",
        epilog="commands:\n" + "\n".join(f"  {k:9} {v}" for k, v in COMMANDS.items()),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("command", choices=sorted(COMMANDS), help="one of: " + ", ".join(COMMANDS))
    if not argv or argv[0] in ("-h", "--help"):
        p.print_help()
        return 0
    args = p.parse_args(argv[:1])
    if args.command == "train":
        from training.train import main as train_main

        return train_main(argv[1:])
    return evaluate_main(argv[1:], prog="python -m training.cli evaluate")


if __name__ == "__main__":
    raise SystemExit(main())
