"""Compare two ``quad-eval`` output folders key by key: ``python -m quad_env.eval.compare OLD NEW``.

Every ``*.json`` of either folder is read and compared as a tree: every old key still there, the same list lengths and
the same values (numbers exactly, unless ``--rtol`` is given); keys the new output adds are not differences (outputs
add keys, never rename them). Timings differ between runs by nature and are left out: any
key that ends in ``_us``, ``_s_wall``, ``wall_s``, names a tick time (``tick_us...``) or a ratio of timings
(``ratio...``, ``...over_pc``), and ``timing.json``'s per-phase sections. Exits 0 when nothing measured moved, 1 with
one line per difference otherwise, 2 for a folder that does not exist.

A refactor keeps every measured result: run ``quad-eval --experiment all`` on the old and the new code on one
machine and compare the folders with this.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

TIMING_KEY = re.compile(r"(_us$|_us_|^tick_us|wall_s$|_s_wall$|^ratio|over_pc$|over_pc_tick$|hqp_without_qp1)")
"""Keys whose values are timings (or ratios of timings): they vary from run to run."""
TIMING_FILES = {"timing.json"}
"""Files made of timings (Table 1): only their non-timing keys are compared."""


def is_timing_key(key: str) -> bool:
    """Whether ``key`` names a timing (left out of the comparison)."""
    return bool(TIMING_KEY.search(key))


def differences(old: Any, new: Any, path: str = "", rtol: float = 0.0) -> Iterator[str]:
    """One line per difference between the JSON trees ``old`` and ``new`` (timing keys skipped)."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in sorted(set(old) | set(new)):
            if is_timing_key(key):
                continue
            where = f"{path}.{key}" if path else key
            if key not in new:
                yield f"{where}: only in the old output"
            elif key not in old:  # an added key moves nothing that was measured
                continue
            else:
                yield from differences(old[key], new[key], where, rtol)
    elif isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            yield f"{path}: {len(old)} entries before, {len(new)} now"
        for i, (a, b) in enumerate(zip(old, new, strict=False)):  # a length difference is reported above
            yield from differences(a, b, f"{path}[{i}]", rtol)
    elif _is_number(old) and _is_number(new):
        if not (old == new or (rtol > 0 and math.isclose(old, new, rel_tol=rtol))):
            yield f"{path}: {old!r} before, {new!r} now"
    elif old != new:
        yield f"{path}: {old!r} before, {new!r} now"


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def compare_folders(old: Path, new: Path, rtol: float = 0.0) -> list[str]:
    """The differences of every JSON file of the two folders (a file in one folder only is one difference)."""
    lines = []
    names = sorted({p.name for p in old.glob("*.json")} | {p.name for p in new.glob("*.json")})
    for name in names:
        a, b = old / name, new / name
        if not a.is_file() or not b.is_file():
            lines.append(f"{name}: only in the {'new' if b.is_file() else 'old'} output")
            continue
        lines += [f"{name}: {line}" for line in differences(json.loads(a.read_text()), json.loads(b.read_text()),
                                                           rtol=rtol)]
    return lines


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser (its options and help)."""
    p = argparse.ArgumentParser(prog="python -m quad_env.eval.compare", description=__doc__.splitlines()[0])
    p.add_argument("old", type=Path, help="the reference output folder (quad-eval --out of the old code)")
    p.add_argument("new", type=Path, help="the output folder to check")
    p.add_argument("--rtol", type=float, default=0.0, help="relative tolerance on numbers (default: exact)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    for folder in (args.old, args.new):
        if not folder.is_dir():
            print(f"compare: error: {folder} is not a folder", file=sys.stderr)
            return 2
    lines = compare_folders(args.old, args.new, args.rtol)
    n = len({*args.old.glob("*.json"), *args.new.glob("*.json")})
    for line in lines:
        print(line)
    print(f"{len(lines)} differences in {n} JSON files ({'timings left out' if not lines else 'timings left out; see above'})")
    return 1 if lines else 0


if __name__ == "__main__":
    raise SystemExit(main())
