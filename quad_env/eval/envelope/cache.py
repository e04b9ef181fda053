"""The finished rollouts of a sweep, one JSON line each (``{"key": spec key, "result": {...}}``), appended as they
finish: an interrupted sweep resumes from it (``--resume``) and reruns no finished rollout.

The file only grows: a sweep without ``--resume`` appends to it (its results are the same for the same key, and a key
read twice keeps its last line). One sweep at a time writes a folder: a second one is refused while the first holds
the lock (``envelope_cache.jsonl.lock``)."""

from __future__ import annotations

import fcntl
import json
from pathlib import Path
from typing import Any

from quad_env.outputs import write_text_atomic


class RolloutCache:
    """Results by spec key, backed by a JSON-lines file (a torn last line, from a kill mid-write, is dropped; any
    other line that is not a cached rollout is a ``ValueError`` naming the file and the line)."""

    def __init__(self, path: Path, resume: bool) -> None:
        self.path = Path(path)
        self.results: dict[str, dict[str, Any]] = {}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = (self.path.parent / f"{self.path.name}.lock").open("w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise ValueError(f"another sweep is writing {self.path.parent} (it holds {self.path.name}.lock); wait for "
                             "it or give this one its own --out") from None
        try:
            self._read(resume)
        except BaseException:
            self.close()
            raise
        self.loaded = len(self.results)

    def _read(self, resume: bool) -> None:
        lines = self.path.read_text().splitlines() if self.path.exists() else []
        kept = []
        for i, line in enumerate(lines, 1):
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                if i == len(lines):  # torn by a kill mid-write: drop it
                    write_text_atomic(self.path, "".join(f"{k}\n" for k in kept))
                    break
                raise ValueError(f"{self.path}:{i} is not JSON: {line[:80]!r}") from None
            if not (isinstance(row, dict) and isinstance(row.get("key"), str) and isinstance(row.get("result"), dict)):
                raise ValueError(f"{self.path}:{i} is not a cached rollout {{\"key\": ..., \"result\": {{...}}}}: "
                                 f"{line[:80]!r}")
            kept.append(line)
            if resume:
                self.results[row["key"]] = row["result"]

    def __contains__(self, key: str) -> bool:
        return key in self.results

    def add(self, key: str, result: dict[str, Any]) -> None:
        self.results[key] = result
        with self.path.open("a") as f:
            f.write(json.dumps({"key": key, "result": result}) + "\n")

    def close(self) -> None:
        """Release the folder for the next sweep."""
        if not self._lock.closed:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
