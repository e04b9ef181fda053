"""Training recipes (``training/recipes/*.json``, ``quad-train --recipe NAME``): each shipped run is one recipe, and a
recipe reproduces the settings its run recorded."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from training import recipe as recipes  # noqa: E402
from training.train_cli import _with_recipe, build_parser, run_options  # noqa: E402
from training.train_cli import main as quad_train

ROOT = Path(__file__).resolve().parents[1]


def _resolved(name: str, *extra: str):
    args, recipe = _with_recipe(build_parser(), ["--recipe", name, *extra])
    return args, recipe, run_options(args)


def _shipped(name: str) -> list[Path]:
    recipe = recipes.load_recipe(name)
    return sorted((ROOT / recipe.shipped).glob("seed_*")) if recipe.shipped else []


def test_every_shipped_learning_folder_is_the_output_of_one_recipe():
    shipped = {recipes.load_recipe(n).shipped for n in recipes.recipe_names()} - {None}
    folders = {f"docs/results/{p.name}" for p in (ROOT / "docs" / "results").glob("learning_*")}
    assert folders == shipped
    assert all((ROOT / s).is_dir() for s in shipped)


@pytest.mark.parametrize("name", recipes.recipe_names())
def test_a_recipe_parses_into_a_run_quad_train_accepts(name):
    args, recipe, o = _resolved(name)
    assert recipe.name == name and args.task == recipe.task and recipe.comment
    assert args.seeds is not None and args.timesteps > 0
    assert o["env_kwargs"] is not None and o["config"][args.algo]


@pytest.mark.parametrize("name", [n for n in recipes.recipe_names() if recipes.load_recipe(n).shipped])
def test_a_shipped_recipe_gives_the_settings_its_runs_recorded(name):
    """env kwargs, warm start, PPO settings, steps (PPO rounds up to whole rollouts), envs and seeds, seed by seed."""
    args, recipe, o = _resolved(name)
    runs = _shipped(name)
    assert [int(p.name[5:]) for p in runs] == [int(s) for s in args.seeds.split(",")]
    for d in runs:
        run = json.loads((d / "run.json").read_text())
        if args.algo == "cma":  # a constant search: its settings, budget and initial mean
            assert (run["task"], run["algo"], run["seed"]) == (args.task, "cma", int(d.name[5:]))
            assert run["env_kwargs"] == o["env_kwargs"] and run["config"] == o["config"]
            assert run["budget_steps"] == args.timesteps >= run["timesteps"] > args.timesteps * 0.8
            assert {k: v for k, v in run["initial_action"].items() if v != 0.0} == (o["init_action"] or {})
            continue
        assert (run["task"], run["algo"], run["n_envs"]) == (args.task, args.algo, args.n_envs)
        assert run["env_kwargs"] == o["env_kwargs"]
        assert run.get("init_action") == o["init_action"] and run.get("init_log_std") == o["init_log_std"]
        assert run.get("hyperparams") == o["hyperparams"]
        config = {**o["config"]}
        config["checkpoint_every_steps"] = args.checkpoint_every or config["checkpoint_every_steps"]
        config["eval_every_steps"] = args.eval_every or config["eval_every_steps"]
        assert run["config"] == config
        n_steps = config[args.algo]["n_steps"] * args.n_envs
        assert args.timesteps <= run["timesteps"] < args.timesteps + n_steps


@pytest.mark.parametrize("name", [n for n in recipes.recipe_names() if recipes.load_recipe(n).shipped])
def test_a_shipped_recipe_names_the_evaluations_its_folder_holds(name):
    recipe = recipes.load_recipe(name)
    assert recipe.evaluations
    for e in recipe.evaluations:
        result = json.loads((ROOT / recipe.shipped / e.folder / "policy_eval.json").read_text())
        assert result["episode_seeds"] == list(range(e.first_seed, e.first_seed + e.episodes))
        if e.versus is not None:  # a constant search: its best constant beside the other recipe's shipped runs
            search = json.loads((_shipped(name)[0] / "run.json").read_text())
            assert result["constant_action"]["action"] == search["best_action"]
            assert [Path(r["dir"]).parts[-2:] for r in result["runs"]] == [d.parts[-2:] for d in _shipped(e.versus)]
        elif e.constant_action is None:
            assert result.get("constant_action") is None
        else:
            held = recipe.train.get("hold_knobs", {})
            assert result["constant_action"]["action"] == {**held, **e.constant_action}


def test_an_option_given_beside_a_recipe_replaces_the_recipes_own():
    args, _, o = _resolved("residual_trot_friction", "--timesteps", "4096", "--seeds", "7")
    assert args.timesteps == 4096 and args.seeds == "7"
    assert o["env_kwargs"]["friction_estimate"] is True and o["held_knobs"]["qp_mu"] == 0.0  # the rest stays


@pytest.mark.parametrize("argv, message", [
    (["--recipe", "residual_walk_tiny"], "unknown recipe 'residual_walk_tiny'; expected one of ['best_constant_residual_trot'"),
    (["--recipe", "../configs/flat"], "unknown recipe '../configs/flat'"),
    (["--train-only"], "--train-only applies to --recipe"),
    (["--eval-episodes", "3"], "--eval-episodes applies to --recipe"),
    (["--recipe", "joint_pd", "--eval-episodes", "0"], "--eval-episodes must be an integer >= 1, got 0"),
])
def test_a_bad_recipe_exits_2_naming_it(argv, message, capfd):
    assert quad_train(argv) == 2
    assert message in capfd.readouterr().err


def _write_recipe(folder: Path, name: str, data: dict) -> None:
    folder.mkdir(exist_ok=True)
    (folder / f"{name}.json").write_text(json.dumps(data))


@pytest.mark.parametrize("data, message", [
    ({"train": {"task": "velocity", "stride": 2}}, "train has no quad-train option ['stride']"),
    ({"train": {"env": "joint_pd"}}, "'train' must be an object of quad-train options with at least 'task'"),
    ({"train": {"task": "velocity"}, "notes": 1}, "unknown entries ['notes']"),
    ({"train": {"task": "velocity"}, "evaluations": [{"folder": "."}]}, "evaluations[0] needs 'folder' and an integer"),
])
def test_a_malformed_recipe_file_exits_2_naming_the_entry(data, message, tmp_path, monkeypatch, capfd):
    monkeypatch.setattr(recipes, "RECIPE_DIR", tmp_path / "recipes")
    _write_recipe(tmp_path / "recipes", "bad", data)
    assert quad_train(["--recipe", "bad", "--out", str(tmp_path / "out")]) == 2
    assert message in capfd.readouterr().err


def test_a_recipe_trains_its_seeds_records_itself_and_runs_its_evaluation(tmp_path, monkeypatch):
    monkeypatch.setattr(recipes, "RECIPE_DIR", tmp_path / "recipes")
    _write_recipe(tmp_path / "recipes", "tiny", {
        "_comment": "a smoke recipe", "shipped": None,
        "train": {"env": "joint_pd", "task": "velocity", "timesteps": 256, "n_steps": 128, "n_envs": 1,
                  "seeds": [0], "eval_every": 1000000, "checkpoint_every": 1000000, "no_progress": True},
        "evaluations": [{"folder": "eval_1", "episodes": 1}]})
    out = tmp_path / "out"
    assert quad_train(["--recipe", "tiny", "--out", str(out)]) == 0
    run = json.loads((out / "seed_0" / "run.json").read_text())
    assert run["env"] == "joint_pd" and run["timesteps"] == 256 and run["task"] == "velocity"
    recorded = json.loads((out / "recipe.json").read_text())
    assert recorded["recipe"] == "tiny" and recorded["options"]["n_steps"] == 128
    result = json.loads((out / "eval_1" / "policy_eval.json").read_text())
    assert result["episode_seeds"] == [20_000] and result["runs"][0]["episodes"] == 1
