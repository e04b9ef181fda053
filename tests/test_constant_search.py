"""The best-constant baseline (``quad-train --algo cma``, training/constant_search.py): CMA-ES over the residual's
action table on the validation seeds, within the PPO run's budget of policy steps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cma")
pytest.importorskip("stable_baselines3")

from training import constant_search as cs  # noqa: E402
from training import recipe as recipes  # noqa: E402
from training.evaluate import VALIDATION_SEED, constant_of_search, evaluate  # noqa: E402
from training.train_cli import main as quad_train  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TROT = {"gait": "trot"}
TROT_ID = "quad_env/AnymalResidual-v0"


def _fake_play(target: np.ndarray, calls: list):
    """An episode whose return is −|a − target|² and that lasts the time limit (500 steps)."""
    def play(env_id, env_kwargs, task, action, seed):
        calls.append((tuple(action), seed))
        a = np.asarray(action)
        return {"return": -float(np.sum((a - target) ** 2)), "success": True, "fell": False,
                "velocity_error_mps": float(np.abs(a - target).sum()), "policy_steps": 500}
    return play


def test_the_search_moves_towards_the_action_of_highest_return_and_keeps_within_its_budget(tmp_path, monkeypatch):
    """On a known objective (return −|a − a*|², a* inside the bounds) CMA-ES ends near a*: the scores are maximised,
    not minimised, and the steps used never exceed the budget."""
    target = np.linspace(-0.6, 0.6, 11)
    calls: list = []
    monkeypatch.setattr(cs, "play", _fake_play(target, calls))
    budget = 8 * 4 * 500 * 40 + 1234
    run = cs.search_constant(TROT_ID, TROT, "velocity", "trot", None, None, budget, 0, tmp_path, progress=False)
    final = np.array([run["best_action"][k] for k in run["knobs"]])
    assert np.abs(final - target).max() < 0.1
    assert run["timesteps"] == 8 * 4 * 500 * 40 <= budget and len(run["generations"]) == 40
    assert all(np.all(np.abs(a) <= 1) for a, _ in calls)
    # Every candidate of a generation plays the same seeds, each generation new ones from the validation set.
    assert run["generations"][0]["seeds"] == [VALIDATION_SEED + j for j in range(4)]
    assert run["generations"][1]["seeds"] == [VALIDATION_SEED + 4 + j for j in range(4)]
    assert (tmp_path / "constant_search.png").is_file()
    assert json.loads((tmp_path / "run.json").read_text())["best_action"] == run["best_action"]


def test_a_target_outside_the_bounds_ends_at_the_bound(tmp_path, monkeypatch):
    target = np.full(11, 1.8)
    monkeypatch.setattr(cs, "play", _fake_play(target, []))
    run = cs.search_constant(TROT_ID, TROT, "velocity", "trot", None, None, 8 * 4 * 500 * 60, 3, tmp_path,
                             progress=False)
    final = np.array([run["best_action"][k] for k in run["knobs"]])
    assert np.all(final <= 1.0) and np.all(final > 0.9)


def test_held_knobs_are_not_searched_and_come_back_at_their_values(tmp_path, monkeypatch):
    calls: list = []
    monkeypatch.setattr(cs, "play", _fake_play(np.zeros(9), calls))
    held = {"torso_dx": 0.0, "qp_mu": 0.5}
    run = cs.search_constant(TROT_ID, TROT, "velocity", "trot", None, held, 8 * 4 * 500, 0, tmp_path,
                             progress=False)
    assert "torso_dx" not in run["knobs"] and len(run["knobs"]) == 9
    assert all(len(a) == 9 for a, _ in calls)
    assert run["best_action"]["qp_mu"] == 0.5 and run["best_action"]["torso_dx"] == 0.0


def test_the_success_objective_ranks_by_success_then_velocity_error():
    ok = {"success": True, "velocity_error_mps": 0.2, "return": 0.0}
    bad = {"success": False, "velocity_error_mps": 0.05, "return": 9.0}
    assert cs.score([ok, ok], "success") > cs.score([ok, bad], "success")
    assert cs.score([{**ok, "velocity_error_mps": 0.1}], "success") > cs.score([ok], "success")
    assert cs.score([ok, bad], "return") == 4.5


def test_a_real_search_is_the_same_on_one_process_or_two(tmp_path):
    """Each episode is a function of (action, seed): the pool changes nothing."""
    settings = {"popsize": 2, "episodes_per_candidate": 1}
    one = cs.search_constant(TROT_ID, TROT, "velocity", "trot", None, None, 1000, 0, tmp_path / "a", settings,
                             progress=False)
    two = cs.search_constant(TROT_ID, TROT, "velocity", "trot", None, None, 1000, 0, tmp_path / "b", settings,
                             jobs=2, progress=False)
    assert one["best_action"] == two["best_action"] and one["generations"] == two["generations"]
    assert 0 < one["timesteps"] <= 1000


@pytest.mark.parametrize("argv, message", [
    (["--timesteps", "0"], "the budget must be an integer > 0 policy steps, got 0"),
    (["--timesteps", "-5"], "the budget must be an integer > 0 policy steps, got -5"),
    (["--timesteps", "1000"], "a budget of 1000 policy steps is below one generation's 16000"),
    (["--hyperparams", "pop_size=4"], "--hyperparams pop_size: cma has no entry 'pop_size'"),
    (["--hyperparams", "objective=distance"], "objective must be one of ['return', 'success'], got 'distance'"),
    (["--hyperparams", "popsize=1"], "popsize must be an integer >= 2, got 1"),
    (["--hyperparams", "sigma0=0"], "sigma0 must be a number in (0, 2]"),
    (["--init-action", "period=1.5"], "--init-action period=1.5: actions lie in [-1, 1]"),
    (["--init-action", "stride=0.5"], "--init-action: unknown knob 'stride' of the trot action table"),
    (["--init-log-std", "period=-2"], "--init-log-std sets PPO's initial noise per knob"),
    (["--env", "joint_pd", "--gait", "walk"], "--algo cma searches a constant action of the residual's table"),
    (["--bench-vec-envs", "1x1"], "--bench-vec-envs does not apply to --algo cma"),
    (["--resume", "results/x"], "--resume does not apply to --algo cma"),
])
def test_a_bad_search_exits_2_naming_the_bad_value(argv, message, tmp_path, capfd):
    base = ["--algo", "cma", "--gait", "trot", "--task", "velocity", "--timesteps", "20000", "--out", str(tmp_path)]
    assert quad_train([*base, *argv]) == 2
    assert message in capfd.readouterr().err
    assert not (tmp_path / "run.json").exists()


def _search_folder(tmp_path: Path, env_kwargs: dict) -> Path:
    (tmp_path / "run.json").write_text(json.dumps({"algo": "cma", "env_kwargs": env_kwargs,
                                                   "best_action": {"period": -0.5}}))
    return tmp_path


def test_a_search_of_another_table_is_refused_beside_the_runs(tmp_path):
    folder = _search_folder(tmp_path, {"gait": "trot", "action_table": "trot_wide"})
    with pytest.raises(ValueError, match="the search ran with action_table='trot_wide', the runs with None"):
        constant_of_search(folder, {"gait": "trot"}, "trot")
    assert constant_of_search(folder, {"gait": "trot", "action_table": "trot_wide"}, "trot") == {"period": -0.5}
    (tmp_path / "run.json").write_text(json.dumps({"algo": "ppo"}))
    with pytest.raises(ValueError, match="not a constant search"):
        constant_of_search(folder, {"gait": "trot"}, "trot")


def test_the_shipped_policies_are_played_beside_a_search_folder(tmp_path):
    (tmp_path / "search").mkdir()
    folder = _search_folder(tmp_path / "search", {"gait": "trot"})
    run = ROOT / "docs" / "results" / "learning_residual_trot" / "seed_0"
    result = evaluate([run], "velocity_hard", 1, tmp_path / "eval", progress=False, constant_action=str(folder))
    assert result["constant_action"]["action"] == {"period": -0.5}
    assert "paired_runs_vs_constant" in result


def test_a_constant_search_recipe_is_evaluated_versus_a_recipe_and_nothing_else(tmp_path, monkeypatch):
    monkeypatch.setattr(recipes, "RECIPE_DIR", tmp_path / "recipes")
    (tmp_path / "recipes").mkdir()
    train = {"task": "velocity", "gait": "trot", "algo": "cma", "seeds": [0]}
    for name, evaluations in (
            ("a", [{"folder": ".", "episodes": 2}]),
            ("b", [{"folder": ".", "episodes": 2, "versus": "nobody"}]),
            ("c", [{"folder": ".", "episodes": 2, "versus": "a", "constant_action": {"period": 0.0}}])):
        (tmp_path / "recipes" / f"{name}.json").write_text(json.dumps({"train": train, "evaluations": evaluations}))
    for name, message in (("a", "is evaluated 'versus' a recipe's runs"), ("b", "unknown recipe 'nobody'"),
                          ("c", "plays its own best constant")):
        with pytest.raises(ValueError, match=message):
            recipes.load_recipe(name)
    (tmp_path / "recipes" / "d.json").write_text(json.dumps({"train": {"task": "velocity"},
                                                            "evaluations": [{"folder": ".", "episodes": 2,
                                                                             "versus": "a"}]}))
    with pytest.raises(ValueError, match="'versus' applies to a constant search"):
        recipes.load_recipe("d")


def test_a_constant_search_recipe_searches_then_plays_its_constant_beside_the_versus_recipes_runs(tmp_path, monkeypatch):
    """``quad-train --recipe`` of a cma recipe: the search, then its evaluation of the other recipe's runs (found in
    OUT/../<versus>/) paired against the search's best constant and zero action."""
    monkeypatch.setattr(recipes, "RECIPE_DIR", tmp_path / "recipes")
    (tmp_path / "recipes").mkdir()
    shipped = json.loads((ROOT / "training" / "recipes" / "residual_trot.json").read_text())
    (tmp_path / "recipes" / "rt.json").write_text(json.dumps({**shipped, "shipped": None}))
    (tmp_path / "recipes" / "bc.json").write_text(json.dumps({
        "train": {"env": "residual", "gait": "trot", "task": "velocity_hard", "algo": "cma", "seeds": [0],
                  "timesteps": 1000, "hyperparams": {"popsize": 2, "episodes_per_candidate": 1}, "no_progress": True},
        "evaluations": [{"folder": "eval_1", "episodes": 1, "versus": "rt"}]}))
    for s in (0, 1, 2):  # the versus recipe's trained runs, where make learning puts them
        (tmp_path / "learn" / "rt").mkdir(parents=True, exist_ok=True)
        (tmp_path / "learn" / "rt" / f"seed_{s}").symlink_to(ROOT / "docs" / "results" / "learning_residual_trot" /
                                                             f"seed_{s}")
    out = tmp_path / "learn" / "bc"
    assert quad_train(["--recipe", "bc", "--out", str(out)]) == 0
    search = json.loads((out / "seed_0" / "run.json").read_text())
    result = json.loads((out / "eval_1" / "policy_eval.json").read_text())
    assert result["constant_action"]["action"] == search["best_action"]
    assert [Path(r["dir"]).name for r in result["runs"]] == ["seed_0", "seed_1", "seed_2"]
    assert result["episode_seeds"] == [20_000] and "paired_runs_vs_constant" in result


def test_a_search_alone_is_played_against_zero_action_on_the_same_seeds(tmp_path, capfd):
    """``quad-policy-eval --constant-action DIR`` without ``--policy``: the constant and zero action, paired by seed;
    a constant of zero action plays the baseline's episodes exactly (the same env, the same seeds)."""
    from training.cli import evaluate_main

    (tmp_path / "search").mkdir()
    (tmp_path / "search" / "run.json").write_text(json.dumps({
        "algo": "cma", "task": "velocity_hard", "env_kwargs": {"gait": "trot"}, "best_action": {"period": 0.0}}))
    out = tmp_path / "eval"
    assert evaluate_main(["--constant-action", str(tmp_path / "search"), "--episodes", "2", "--out", str(out),
                          "--no-progress", "--jobs", "2"]) == 0
    assert "paired by seed, constant − zero action" in capfd.readouterr().out
    result = json.loads((out / "policy_eval.json").read_text())
    assert result["task"] == "velocity_hard" and result["episode_seeds"] == [20_000, 20_001]
    assert result["constant_action"]["per_episode"] == result["baseline"]["per_episode"]
    assert result["paired_constant_vs_baseline"]["success_rate_difference"] == 0.0
    assert (out / "policy_eval.png").exists()


def test_evaluating_without_policies_needs_a_search_folder(tmp_path, capfd):
    from training.cli import evaluate_main

    assert evaluate_main(["--constant-action", "period=0.5", "--out", str(tmp_path / "e")]) == 2
    assert "give --policy DIR..., or --constant-action DIR" in capfd.readouterr().err
    (tmp_path / "run.json").write_text(json.dumps({"algo": "ppo"}))
    assert evaluate_main(["--constant-action", str(tmp_path), "--out", str(tmp_path / "e")]) == 2
    assert "not a constant search" in capfd.readouterr().err
