"""Writing outputs safely: a JSON file appears whole or not at all, and an output folder is checked before any work.

A reader (a report, a resumed sweep, a second process) never sees half a file: :func:`write_json_atomic` writes a
temporary file beside the target and renames it over the target (``os.replace`` is atomic on one file system).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename; returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json_atomic(path: Path, data: Any, **dumps: Any) -> Path:
    """``json.dumps(data, **dumps)`` written to ``path`` atomically (:func:`write_text_atomic`)."""
    return write_text_atomic(path, json.dumps(data, **dumps) + "\n")


def check_output_folder(path: Path, flag: str = "--out") -> Path:
    """``path`` as an output folder: ``ValueError`` naming it when it exists as something else than a folder."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path} is a file; it names the output folder")
    return path
