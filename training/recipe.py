"""Training recipes: each shipped learning run as one file, ``training/recipes/<name>.json``, run by
``quad-train --recipe NAME`` (``make learning RECIPE=NAME``).

A recipe holds everything that made the run: the env, gait, task, action knobs (table, held knobs, warm start,
friction estimate), the reward, the PPO settings (the task's hyperparameter file, ``training/configs/<task>.json``, and
the recipe's ``hyperparams`` replacing entries of it), the policy steps, the seeds, and the evaluations made of it
afterwards. Its ``train`` block uses quad-train's own option names, so that a recipe is exactly a command line; an
option given on the command line beside ``--recipe`` replaces the recipe's (``--timesteps 2048`` for a smoke run,
``--out``, ``--jobs``, ``--backend``) and the run's ``run.json`` records what was used.

File layout::

    {"_comment": "what the run asks and where its numbers are",
     "train": {"env": "residual", "gait": "trot", "task": "velocity_hard", "timesteps": 300000, "n_envs": 1,
               "seeds": [0, 1, 2], "hold_knobs": {"torso_dx": 0.0}, "init_action": {"period": -0.75}, ...},
     "evaluations": [{"folder": "eval_100", "episodes": 100, "constant_action": {"period": -0.75}}],
     "shipped": "docs/results/learning_residual_trot_friction"}

``shipped`` names the folder of ``docs/results/`` holding the run (models, ``run.json``, evaluations), or is null for a
variant whose folder was pruned: its numbers stay in ``docs/results.md``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from training.evaluate import HELD_OUT_SEED

RECIPE_DIR = Path(__file__).resolve().parent / "recipes"

NAMED_ACTIONS = ("hold_knobs", "init_action", "init_log_std")
"""Train options given as {knob: value} in a recipe and as ``NAME=V,...`` on the command line."""


@dataclass(frozen=True)
class Evaluation:
    """One evaluation of a recipe's runs (:func:`training.evaluate.evaluate`) on held-out seeds ``first_seed + i``."""

    folder: str
    """Where ``policy_eval.json`` goes, relative to the recipe's output folder ("." for the folder itself)."""
    episodes: int
    constant_action: dict[str, float] | None = None
    """The constant action (no learning) the runs are also paired against; None: zero action alone."""
    first_seed: int = HELD_OUT_SEED
    versus: str | None = None
    """A constant-search recipe (``algo`` cma): the recipe whose trained runs are played beside its best constant
    (their seed folders in ``OUT/../<versus>/``, else that recipe's shipped folder); the constant is this search's."""


@dataclass(frozen=True)
class Recipe:
    name: str
    comment: str
    train: dict[str, Any]
    """quad-train options by their ``argparse`` names (``n_envs``, ``hold_knobs``), values as JSON."""
    evaluations: tuple[Evaluation, ...] = field(default_factory=tuple)
    shipped: str | None = None

    @property
    def task(self) -> str:
        return self.train["task"]

    @property
    def shipped_path(self) -> Path | None:
        """The shipped folder as a path (``shipped`` is relative to the project's root), or None."""
        return None if self.shipped is None else RECIPE_DIR.parent.parent / self.shipped


def recipe_names() -> list[str]:
    """The recipes shipped in ``training/recipes/``, sorted."""
    return sorted(p.stem for p in RECIPE_DIR.glob("*.json"))


def recipe_path(name: str) -> Path:
    """The file of recipe ``name``; ``ValueError`` naming the recipes when there is none (checked before a path is
    built from the name)."""
    if name not in recipe_names():
        raise ValueError(f"unknown recipe {name!r}; expected one of {recipe_names()} (training/recipes/)")
    return RECIPE_DIR / f"{name}.json"


def load_recipe(name: str, train_options: set[str] | None = None) -> Recipe:
    """Recipe ``name`` read and checked: ``ValueError`` naming the file and the bad entry (an unknown top-level key,
    an unknown train option when ``train_options`` is given, an evaluation without its episodes)."""
    path = recipe_path(name)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"recipe {path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"recipe {path} must hold a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - {"_comment", "train", "evaluations", "shipped"})
    if unknown:
        raise ValueError(f"recipe {path}: unknown entries {unknown}; expected _comment, train, evaluations, shipped")
    train = data.get("train")
    if not isinstance(train, dict) or "task" not in train:
        raise ValueError(f"recipe {path}: 'train' must be an object of quad-train options with at least 'task'")
    if train_options is not None:
        bad = sorted(set(train) - train_options)
        if bad:
            raise ValueError(f"recipe {path}: train has no quad-train option {bad}; options: {sorted(train_options)}")
    evaluations = []
    for i, e in enumerate(data.get("evaluations", [])):
        if not isinstance(e, dict) or not isinstance(e.get("episodes"), int) or "folder" not in e:
            raise ValueError(f"recipe {path}: evaluations[{i}] needs 'folder' and an integer 'episodes', got {e!r}")
        extra = sorted(set(e) - {"folder", "episodes", "constant_action", "first_seed", "versus"})
        if extra:
            raise ValueError(f"recipe {path}: evaluations[{i}] has unknown entries {extra}")
        cma = train.get("algo") == "cma"
        if cma != ("versus" in e):
            raise ValueError(f"recipe {path}: evaluations[{i}]: " + (
                "a constant search (algo cma) is evaluated 'versus' a recipe's runs" if cma else
                "'versus' applies to a constant search (algo cma)"))
        if cma and "constant_action" in e:
            raise ValueError(f"recipe {path}: evaluations[{i}]: a constant search plays its own best constant, "
                             "not a 'constant_action'")
        if cma:
            recipe_path(e["versus"])  # ValueError naming the recipes
        evaluations.append(Evaluation(**e))
    return Recipe(name, data.get("_comment", ""), train, tuple(evaluations), data.get("shipped"))


def named_action_text(values: dict[str, float]) -> str:
    """{knob: value} → ``"knob=value,..."``, the command line's form (:func:`training.named_action.parse_named_action`)."""
    return ",".join(f"{k}={float(v)!r}" for k, v in values.items())


def as_defaults(recipe: Recipe) -> dict[str, Any]:
    """The recipe's train block as quad-train's parser defaults (the command line's text forms)."""
    out: dict[str, Any] = {}
    for key, value in recipe.train.items():
        if key in NAMED_ACTIONS:
            out[key] = named_action_text(value)
        elif key == "seeds":
            out[key] = ",".join(str(int(s)) for s in value)
        elif key == "hyperparams":
            out[key] = [f"{k}={json.dumps(v)}" for k, v in value.items()]
        else:
            out[key] = value
    return out
