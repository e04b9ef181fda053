"""Hyperparameters changed from the command line: ``quad-train --hyperparams learning_rate=1e-4
policy_kwargs.log_std_init=-2`` replaces those entries of the task's file (``training/configs/<task>.json``) for one
run, which ``run.json`` records (``hyperparams`` and the whole ``config``).

A key names an entry the file already has for the algorithm (dotted for a nested one), so that a typo fails instead of
reaching stable-baselines3 as an unknown keyword or being silently ignored; a value is read as JSON (``1e-4``,
``[64, 64]``, ``true``), else kept as text.
"""

from __future__ import annotations

import copy
import json
from typing import Any


def parse_hyperparams(items: list[str]) -> dict[str, Any]:
    """``["a=1", "b.c=[2, 3]"]`` → {"a": 1, "b.c": [2, 3]}; ``ValueError`` naming an entry that is not KEY=VALUE or a
    repeated key."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--hyperparams entries are KEY=VALUE, got {item!r}")
        if key in out:
            raise ValueError(f"--hyperparams repeats {key!r}")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text.strip()
    return out


def apply_hyperparams(cfg: dict[str, Any], algo: str, hyperparams: dict[str, Any]) -> dict[str, Any]:
    """A copy of the task's configuration with ``hyperparams`` replacing entries of ``cfg[algo]``; ``ValueError``
    naming a key the file does not have (and the keys it has there)."""
    cfg = copy.deepcopy(cfg)
    for key, value in hyperparams.items():
        node, parts = cfg[algo], key.split(".")
        for depth, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                have = sorted(node) if isinstance(node, dict) else []
                where = ".".join([algo, *parts[:depth]])
                raise ValueError(f"--hyperparams {key}: {where} has no entry {part!r}; it has {have}")
            if depth == len(parts) - 1:
                node[part] = value
            else:
                node = node[part]
    return cfg
