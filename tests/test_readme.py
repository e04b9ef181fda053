"""The README's Python examples run as written (one namespace, in order)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readmes_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 2, "the env and controller examples"
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)  # noqa: S102 - the project's own README
    assert namespace["out"].tau.shape == (12,)


def _readme_commands() -> list[str]:
    """Every command line of the README's bash blocks (continuations joined, comments dropped)."""
    lines = []
    for block in re.findall(r"```bash\n(.*?)```", README.read_text(), flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #", 1)[0].strip()
            if line and not line.startswith("#"):
                lines.append(line)
    return lines


def test_the_readme_has_at_most_300_lines():
    assert len(README.read_text().splitlines()) <= 300


def test_every_command_the_readme_shows_is_one_the_project_has_with_options_it_takes():
    """Each quad-* and python -m command parses with its own parser (its options exist and take these values); each
    make target is one of the Makefile's. The commands that run for minutes run in CI as `make eval` and the tests'
    own runs of each experiment and of training."""
    import shlex

    from quad_env.eval import bench, cli, compare
    from training import cli as training_cli
    from training import train_cli

    parsers = {"quad-eval": cli.build_parser, "quad-bench": bench.build_parser, "quad-train": train_cli.build_parser,
               "quad-policy-eval": training_cli.evaluate_parser, "python -m quad_env.eval.compare": compare.build_parser}
    makefile = (README.parent / "Makefile").read_text()
    seen = set()
    for line in _readme_commands():
        if line.startswith("make "):
            target = line.split()[1]
            assert re.search(rf"^{re.escape(target)}:", makefile, flags=re.M), line
            seen.add("make")
            continue
        name = next((n for n in parsers if line.startswith(n + " ")), None)
        assert name is not None, f"the README shows a command the project has no parser for: {line}"
        args = shlex.split(line[len(name):])
        parsers[name]().parse_args(args)  # SystemExit on an unknown option or a bad value
        seen.add(name)
    assert seen == {"make", *parsers}, f"commands the README no longer shows: {set(parsers) - seen}"
