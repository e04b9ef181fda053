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


PACKAGES = ("controllers", "quad_env", "training")
OPTIONAL_DEPENDENCIES = {"stable_baselines3", "torch", "tensorboard", "rich", "cma", "ray", "grpc", "quadprog"}
"""The extras (``train``, ``distributed``) and the bench's optional QP baseline: imported where they are used."""
FLOORS = (
    ("controllers",),
    ("quad_env.sim",),
    ("quad_env.loop", "quad_env.metrics", "quad_env.odometry", "quad_env.outputs", "quad_env.processes"),
    ("quad_env", "quad_env.envs"),
    ("quad_env.eval",),
    ("training",),
)
"""The dependency floors, lowest first: a module imports only from its own floor or the ones below (``quad_env`` is
the package that registers the envs)."""


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            mods[".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)] = path
    return mods


def _import_targets(node: ast.AST, mods: dict[str, Path]) -> list[str]:
    """The project modules (or outside top-level packages) an import statement names."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom) and node.module:
        return [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in mods else node.module for a in node.names]
    return []


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    graph = {}
    for name, path in mods.items():
        graph[name] = {t for node in ast.walk(ast.parse(path.read_text())) for t in _import_targets(node, mods)
                       if t in mods and t != name}
    return graph


def _floor(module: str) -> int:
    best, level = -1, None
    for i, prefixes in enumerate(FLOORS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, level = len(prefix), i
    assert level is not None, f"{module} has no floor in FLOORS"
    return level


def test_no_module_imports_from_a_higher_floor():
    bad = [f"{m} (floor {_floor(m)}) imports {t} (floor {_floor(t)})" for m, targets in _graph().items()
           for t in targets if _floor(t) > _floor(m)]
    assert not bad, "\n".join(bad)


def test_the_project_has_no_import_circle():
    graph = _graph()
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_imports_inside_functions_are_only_of_optional_dependencies():
    mods = _modules()
    bad = []
    for name, path in mods.items():
        for fn in ast.walk(ast.parse(path.read_text())):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(fn):
                    for target in _import_targets(node, mods):
                        if target.split(".")[0] not in OPTIONAL_DEPENDENCIES:
                            bad.append(f"{name}.{fn.name} imports {target}")
    assert not bad, "\n".join(bad)


_NAMES = r"""["'](?:walk|trot|stand|pc|hqp)["']"""
_COMPARED = re.compile(rf"""(?:==|!=|\bin\b)\s*\(?\s*{_NAMES}|{_NAMES}\s*(?:==|!=)""")


def test_no_gait_or_controller_name_is_compared_outside_the_registries_and_the_gait_files():
    """A gait or a controller is an entry of a registry (controllers/gaits/registry.py, controllers/wbc/registry.py):
    the CLI, the envs, the envelope, the bench and training read the entry instead of comparing names."""
    allowed = {ROOT / "controllers" / "wbc" / "registry.py"}
    bad = []
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            if path in allowed or path.parent == ROOT / "controllers" / "gaits":
                continue
            for i, line in enumerate(path.read_text().splitlines(), 1):
                if _COMPARED.search(line):
                    bad.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_the_name_check_catches_the_comparisons_it_is_for():
    for line in ('if gait == "walk":', "kind not in ('pc', 'hqp')", '"trot" != g', "x = a if name in (\"hqp\",) else b"):
        assert _COMPARED.search(line), line
    for line in ('gait: str = "walk"', 'ROWS = {"pc_walk": ("pc", "walk")}', 'make_gait(s, sc, "stand")'):
        assert not _COMPARED.search(line), line
