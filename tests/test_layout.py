"""The layout keeps its promises: the dependency direction, one home for robot names and for the plane, and
command lines that list every command."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_controllers_know_nothing_of_mujoco_gymnasium_or_the_envs():
    for path in (ROOT / "controllers").rglob("*.py"):
        bad = _imports(path) & {"mujoco", "gymnasium", "quad_env", "training"}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_quad_env_imports_nothing_from_training():
    for path in (ROOT / "quad_env").rglob("*.py"):
        assert "training" not in _imports(path), f"{path.relative_to(ROOT)} imports training"


_ANYMAL_LINK = re.compile(r"""["'](?:[A-Z]{2}_)?(?:ADAPTER|SHANK|THIGH|HIP|base_inertia)["']|_ADAPTER\b|base_inertia""")


def test_no_module_outside_controllers_robots_names_an_anymal_link():
    for path in [*(ROOT / "controllers").rglob("*.py"), *(ROOT / "quad_env").rglob("*.py"), *(ROOT / "training").rglob("*.py")]:
        if "robots" in path.parts:
            continue
        found = _ANYMAL_LINK.findall(path.read_text())
        assert not found, f"{path.relative_to(ROOT)} names {found}"


def test_no_experiment_passes_one_ground_normal_to_the_metrics():
    for path in (ROOT / "quad_env" / "eval" / "experiments").glob("*.py"):
        assert "scenario.ground_normal" not in path.read_text(), path.name


def test_quad_eval_help_lists_every_command():
    out = subprocess.run([sys.executable, "-m", "quad_env.eval.cli", "--help"], capture_output=True, text=True, check=True).stdout
    for command in ("quad-eval", "quad-bench", "quad-train", "quad-policy-eval", "--robot", "anymal_c"):
        assert command in out


def test_training_cli_help_lists_every_command():
    out = subprocess.run([sys.executable, "-m", "training.cli", "--help"], capture_output=True, text=True, check=True).stdout
    assert "train" in out and "evaluate" in out
    out = subprocess.run([sys.executable, "-m", "training.cli", "evaluate", "--help"], capture_output=True, text=True,
                         check=True).stdout
    assert "--policy" in out and "--episodes" in out
