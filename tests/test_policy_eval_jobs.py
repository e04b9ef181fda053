"""Held-out policy evaluation in parallel processes gives the same figures as in one."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

SHIPPED = Path(__file__).resolve().parents[1] / "docs" / "results" / "learning_residual_trot"


@pytest.mark.slow  # four 10 s episodes and two spawned processes
def test_a_policy_evaluation_in_two_processes_writes_the_same_json_as_in_one(tmp_path):
    from training.evaluate import evaluate

    run = sorted(p for p in SHIPPED.glob("seed_*") if (p / "model.zip").exists())[:1]
    evaluate(run, "velocity", 1, tmp_path / "one", progress=False)
    evaluate(run, "velocity", 1, tmp_path / "two", progress=False, jobs=2)
    one = json.loads((tmp_path / "one" / "policy_eval.json").read_text())
    two = json.loads((tmp_path / "two" / "policy_eval.json").read_text())
    assert one == two
    assert one["runs"][0]["episodes"] == 1 and one["baseline"]["episodes"] == 1


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True])
def test_a_policy_evaluation_refuses_a_job_count_that_is_not_a_positive_integer(tmp_path, jobs):
    from training.evaluate import evaluate

    run = sorted(SHIPPED.glob("seed_*"))[:1]
    with pytest.raises(ValueError, match="--jobs must be an integer >= 1"):
        evaluate(run, "velocity", 1, tmp_path, progress=False, jobs=jobs)
