"""The finished rollouts of a sweep, one JSON line each (``{"key": spec key, "result": {...}}``), appended as they
finish: an interrupted sweep resumes from it (``--resume``) and reruns no finished rollout."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


class RolloutCache:
    """Results by spec key, backed by a JSON-lines file (a torn last line, from a kill mid-write, is ignored)."""

    def __init__(self, path: Path, resume: bool) -> None:
        self.path = Path(path)
        self.results: dict[str, dict[str, Any]] = {}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if resume and self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue
                self.results[row["key"]] = row["result"]
        # Rewrite what was read (drops a torn line), or start empty.
        with self.path.open("w") as f:
            for key, result in self.results.items():
                f.write(json.dumps({"key": key, "result": result}) + "\n")
        self.loaded = len(self.results)

    def __contains__(self, key: str) -> bool:
        return key in self.results

    def add(self, key: str, result: dict[str, Any]) -> None:
        self.results[key] = result
        with self.path.open("a") as f:
            f.write(json.dumps({"key": key, "result": result}) + "\n")
