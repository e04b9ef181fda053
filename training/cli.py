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

from training.evaluate import HELD_OUT_SEED, VALIDATION_SEED, evaluate, floor_mu_bin_label
from training.evaluate_constant import evaluate_constant
from training.learning import run
from training.train_cli import main as train_main

COMMANDS = {
    "learning": "the learning comparison of quad-train runs (residual vs from scratch); see `learning --help`",
    "train": "train a residual policy (PPO or SAC) over the impedance + QP controller; see `train --help`",
    "evaluate": "evaluate trained policies (one or several seeds) against the analytic controller on held-out seeds; see `evaluate --help`",
}


def evaluate_parser(prog: str = "quad-policy-eval") -> argparse.ArgumentParser:

    p = argparse.ArgumentParser(
        prog=prog, description="Evaluate trained policies (quad-train run folders: residual or from-scratch; several "
        "seeds are reported each and pooled, with 95 %% intervals) against the analytic controller (the residual env at "
        "zero action) on the same held-out seeds; writes OUT/policy_eval.json and policy_eval.png.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--policy", type=Path, nargs="+", default=None,
                   help="one or more run folders (model.zip, vecnormalize.pkl, run.json), e.g. the seeds of one method; "
                   "model.zip and vecnormalize.pkl are unpickled: load only folders you trust. Without it, "
                   "--constant-action DIR plays that search's best constant against zero action alone")
    p.add_argument("--task", default=None, help="task of the residual env (quad_env.envs.tasks); default 'hard', or "
                   "with --constant-action DIR and no --policy the search's own task")
    p.add_argument("--episodes", type=int, default=20, help="held-out episodes")
    p.add_argument("--first-seed", type=int, default=HELD_OUT_SEED,
                   help=f"the episodes' seeds are FIRST_SEED + i: {HELD_OUT_SEED} the held-out set results are reported "
                   f"on; {VALIDATION_SEED} a validation set, for choosing a warm start or a constant action without "
                   "those episodes")
    p.add_argument("--out", type=Path, default=Path("results/eval"), help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--jobs", type=int, default=1, help="processes: the runs and the baseline are rolled out in "
                   "parallel, each one's episodes in seed order in its own env (the same JSON for any number)")
    p.add_argument("--constant-action", default=None, metavar="NAME=V,...|DIR",
                   help="also play the baseline's env at this constant action (knobs of the action table, "
                        "quad_env/envs/residual_actions.py, in [-1, 1]; no learning), or at the best constant of the "
                        "search in DIR (quad-train --algo cma), on the same seeds: policy_eval.json "
                        "constant_action, paired_constant_vs_baseline and paired_runs_vs_constant")
    return p


def _falls_by_mu_line(bins: list[dict]) -> str:
    """``falls_by_floor_mu`` as one line: "μ < 0.35 3/15, 0.35 ≤ μ < 0.50 1/25, μ ≥ 0.50 0/60"."""

    return ", ".join(f"{floor_mu_bin_label(b)} {b['falls']}/{b['episodes']}" for b in bins)


def evaluate_main(argv: list[str] | None = None, prog: str = "quad-policy-eval") -> int:
    """``quad-policy-eval``: prints the policy's and the baseline's figures and the success-rate difference."""
    args = evaluate_parser(prog).parse_args(argv)

    if args.policy is None:
        return _constant_only(args, prog)
    try:
        r = evaluate(args.policy, args.task or "hard", args.episodes, args.out, progress=not args.no_progress,
                     jobs=args.jobs, constant_action=args.constant_action, first_seed=args.first_seed)
    except (ValueError, FileNotFoundError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    for name in ("policy", "baseline", "constant_action"):
        if name not in r:
            continue
        x = r[name]
        upright = x["mean_velocity_error_no_fall_mps"]
        print(f"{name:9} success={x['success_rate']:.2f} velocity_error={x['mean_velocity_error_mps']:.3f} m/s "
              f"({'every episode fell' if upright is None else f'{upright:.3f} without the falls'}, "
              f"{100 * x['velocity_error_share_of_falls']:.0f} % from them) return={x['mean_return']:.1f} "
              f"falls={x['falls']}/{x['episodes']} per episode: torque saturation "
              f"{x['torque_saturation_ticks_per_episode']:.0f} ticks, friction-cone edge "
              f"{x['friction_cone_violation_ticks_per_episode']:.0f} ticks; qp_failures={x['qp_failures']}")
        if x.get("falls_by_floor_mu"):
            print(f"{'':9} falls by floor μ: {_falls_by_mu_line(x['falls_by_floor_mu'])}")
    lo, hi = r["success_rate_difference_ci95"]
    print(f"success-rate difference {r['success_rate_difference']:+.2f} (95 % CI {lo:+.2f} … {hi:+.2f}); "
          f"wrote {args.out}/policy_eval.json")
    p = r["paired"]
    (slo, shi), red = p["success_rate_difference_ci95"], p["velocity_error_reduction_ci95"]
    print(f"paired by seed: success {p['success_rate_difference']:+.2f} (95 % CI {slo:+.2f} … {shi:+.2f}), velocity "
          f"error reduction " + ("n/a" if p["velocity_error_reduction"] is None else
                                 f"{100 * p['velocity_error_reduction']:.1f} %") +
          ("" if red is None else f" (95 % CI {100 * red[0]:.1f} … {100 * red[1]:.1f} %)"))
    for key, label in (("paired_constant_vs_baseline", "constant action vs baseline"),
                       ("paired_runs_vs_constant", "runs vs constant action")):
        if key in r:
            q = r[key]
            lo, hi = q["velocity_error_difference_mps_ci95"]
            print(f"paired, {label}: success {q['success_rate_difference']:+.2f}, velocity error "
                  f"{q['velocity_error_difference_mps']:+.4f} m/s (95 % CI {lo:+.4f} … {hi:+.4f})")
    return 0


def _constant_only(args: argparse.Namespace, prog: str) -> int:
    """``--constant-action DIR`` without ``--policy``: the search's best constant against zero action."""
    if args.constant_action is None or not Path(args.constant_action).is_dir():
        print(f"{prog}: error: give --policy DIR..., or --constant-action DIR (a quad-train --algo cma run folder) to "
              f"evaluate a constant alone; got --constant-action {args.constant_action!r}", file=sys.stderr)
        return 2
    try:
        r = evaluate_constant(Path(args.constant_action), args.task, args.episodes, args.out,
                              progress=not args.no_progress, jobs=args.jobs, first_seed=args.first_seed)
    except (ValueError, FileNotFoundError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    for name in ("constant_action", "baseline"):
        x = r[name]
        lo, hi = x["success_rate_ci95"]
        elo, ehi = x["mean_velocity_error_mps_ci95"]
        print(f"{name:15} success={x['success_rate']:.2f} (95 % CI {lo:.2f} … {hi:.2f}) velocity_error="
              f"{x['mean_velocity_error_mps']:.3f} m/s (95 % CI {elo:.3f} … {ehi:.3f}) falls={x['falls']}/{x['episodes']}")
    q = r["paired_constant_vs_baseline"]
    slo, shi = q["success_rate_difference_ci95"]
    lo, hi = q["velocity_error_difference_mps_ci95"]
    print(f"paired by seed, constant − zero action: success {q['success_rate_difference']:+.2f} (95 % CI {slo:+.2f} … "
          f"{shi:+.2f}), velocity error {q['velocity_error_difference_mps']:+.4f} m/s (95 % CI {lo:+.4f} … {hi:+.4f}); "
          f"wrote {args.out}/policy_eval.json")
    return 0


def learning_main(argv: list[str] | None = None, prog: str = "python -m training.cli learning") -> int:
    """``quad-eval --experiment learning --runs DIR...``: learning.json and learning.png."""
    p = argparse.ArgumentParser(prog=prog, description="Compare quad-train runs (e.g. three seeds of the residual trot "
                                "and three of the joint-PD policy from scratch): success and velocity error against "
                                "policy steps and wall-clock time, mean and spread over seeds, beside the zero-action "
                                "trot; writes OUT/learning.json and learning.png.",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--runs", type=Path, nargs="+", required=True, help="quad-train run folders")
    p.add_argument("--out", type=Path, default=Path("results/eval"), help="output folder")
    p.add_argument("--baseline-episodes", type=int, default=20, help="held-out episodes of the zero-action trot")
    args = p.parse_args(argv)

    try:
        r = run(args.runs, args.out, args.baseline_episodes)
    except (ValueError, FileNotFoundError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    print(f"baseline (zero-action trot): success {r['baseline']['success_rate']:.2f}, velocity error "
          f"{r['baseline']['mean_velocity_error_mps']:.3f} m/s")
    for label, m in r["methods"].items():
        final = m["success_rate_mean"][-1]
        reach = m["steps_to_baseline_success"]
        print(f"{label}: {len(m['runs'])} runs, final success {final if final is None else round(final, 2)}; "
              + ("did not reach the baseline's success within the budget" if reach is None else
                 f"reached the baseline's success at {reach:.0f} steps, {m['wall_s_to_baseline_success'] / 60:.1f} min"))
    print(f"wrote {args.out}/learning.json and learning.png")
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

        return train_main(argv[1:])
    if args.command == "learning":
        return learning_main(argv[1:])
    return evaluate_main(argv[1:], prog="python -m training.cli evaluate")


if __name__ == "__main__":
    raise SystemExit(main())
