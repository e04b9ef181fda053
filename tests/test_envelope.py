"""The robustness envelope: bisection over seeded points, canonical rollouts, identical results on any backend and
worker count, resuming a killed sweep without rerunning a finished rollout, and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from quad_env.eval.envelope.bisect import BELOW_RANGE, Bisection
from quad_env.eval.envelope.rollout import RolloutSpec

REDUCED = ["--experiment", "envelope", "--rows", "pc_stand,pc_walk", "--limits", "push,mu", "--directions", "left",
           "--envelope-seeds", "2", "--need", "2", "--bisect-steps", "1", "--rollout-s", "4", "--no-progress"]
"""A reduced sweep: 2 rows, 2 seeds, one bisection step, 4 s rollouts (a push at 3 s is in them)."""


class _Spec:
    def __init__(self, value, seed):
        self.value, self.seed, self.key = value, seed, f"{value}:{seed}"


def _bisect(threshold, safe=0.0, hard=40.0, steps=4, seeds=(0, 1, 2, 3, 4), need=4, flaky=()):
    """Run a bisection against a fake judge: a seed holds below ``threshold`` (seeds in ``flaky`` never hold)."""
    b = Bisection("x", safe, hard, steps, seeds, need, _Spec,
                  lambda spec, result: result["held"])
    runs = 0
    while not b.done:
        specs = b.wanted()
        runs += len(specs)
        held = (lambda v: v <= threshold) if safe < hard else (lambda v: v >= threshold)
        b.tell({s.key: {"held": held(s.value) and s.seed not in flaky} for s in specs})
    return b, runs


def test_a_bisection_brackets_the_limit_to_its_resolution_and_reports_the_largest_value_that_held():
    b, runs = _bisect(13.3)
    assert b.result == pytest.approx(12.5)  # 40 / 2^4 resolution: 20, 10, 15, 12.5 → 12.5
    assert [p["value"] for p in b.points] == [0.0, 20.0, 10.0, 15.0, 12.5]
    assert runs == 4 * len(b.points)  # 4 seeds held or two failed each time: the 5th never needed
    low, _ = _bisect(0.3, safe=1.0, hard=0.05)  # a lower limit (floor μ): the smallest value that held
    assert low.result <= 0.3 + (1.0 - 0.05) / 16 and low.result >= 0.3


def test_a_point_holds_with_four_of_five_seeds_and_the_fifth_runs_only_after_one_failure():
    b, runs = _bisect(13.3, flaky=(2,))
    assert b.result == pytest.approx(12.5)  # one seed always falls: 4 of 5 still hold
    assert all(p["seeds_run"] == 5 for p in b.points if p["held"])
    b2, _ = _bisect(13.3, flaky=(1, 2))  # two always fall: nothing holds, not even the safe end
    assert b2.result == BELOW_RANGE and len(b2.points) == 1


def test_a_range_whose_safe_end_fails_is_below_range_and_one_that_never_fails_ends_at_its_hard_end():
    b, _ = _bisect(-1.0)
    assert b.result == BELOW_RANGE and not b.at_range_end
    b, _ = _bisect(100.0)
    assert b.result == 40.0 and b.at_range_end
    with pytest.raises(ValueError, match="need must be in"):
        Bisection("x", 0, 1, 2, (0, 1), 3, _Spec, lambda s, r: True)


def test_a_rollout_spec_is_canonical_so_equal_worlds_share_one_key():
    a = RolloutSpec("pc_walk", push_Ns=0.0, push_dir="left", random_phase=True)
    assert a == RolloutSpec("pc_walk") and a.key == RolloutSpec("pc_walk").key
    assert RolloutSpec("pc_walk", slope_deg=-0.0).key == RolloutSpec("pc_walk").key
    assert RolloutSpec("pc_trot", command=(0.5, 0, 0)).command is None  # the trot's nominal command
    spec = RolloutSpec("hqp_trot", push_Ns=12.5, push_dir="back_left", seed=3, command=(1.5, 0.0, 0.0))
    assert RolloutSpec.from_key(spec.key) == spec


def _numbers(path):
    """envelope.json without what may differ between runs of the same sweep (times, backend, workers, cache)."""
    data = json.loads(path.read_text())
    data.pop("run")
    for row in data["rows"]:
        row.pop("wall_s")
    return data


@pytest.mark.slow
def test_the_reduced_envelope_gives_identical_numbers_on_one_or_two_workers_and_on_ray(tmp_path):
    from quad_env.eval.cli import main as quad_eval

    results = {}
    for name, extra in (("local1", ["--jobs", "1"]), ("local2", ["--jobs", "2"]),
                        ("ray", ["--backend", "ray", "--jobs", "2"])):
        assert quad_eval([*REDUCED, *extra, "--out", str(tmp_path / name)]) == 0
        results[name] = _numbers(tmp_path / name / "envelope.json")
    assert results["local1"] == results["local2"] == results["ray"]
    rows = {r["row"]: r for r in results["local1"]["rows"]}
    assert set(rows) == {"pc_stand", "pc_walk"} and results["local1"]["rollouts"] > 10
    for row in rows.values():
        assert set(row) >= {"controller", "gait", "push_impulse_Ns", "min_floor_mu", "max_payload_kg",
                            "max_slope_deg", "max_command", "rollouts", "wall_s"} - {"wall_s"}
        assert isinstance(row["push_impulse_Ns"]["left"], float) and row["push_impulse_Ns"]["right"] is None
    assert (tmp_path / "local1" / "envelope_push.png").exists()


@pytest.mark.slow
def test_a_killed_sweep_resumes_from_its_cache_and_reruns_no_finished_rollout(tmp_path):
    from quad_env.eval.cli import main as quad_eval

    full = tmp_path / "full"
    assert quad_eval([*REDUCED, "--jobs", "1", "--out", str(full)]) == 0
    total = json.loads((full / "envelope.json").read_text())["rollouts"]
    cut = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "quad_env.eval.cli", *REDUCED, "--jobs", "1", "--out", str(cut)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    cache = cut / "envelope_cache.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and (not cache.exists() or len(cache.read_text().splitlines()) < 6):
        time.sleep(0.2)
    proc.kill()
    proc.wait()
    finished = len(cache.read_text().splitlines())
    assert 6 <= finished < total, "the sweep was to be killed half-way"
    assert quad_eval([*REDUCED, "--jobs", "1", "--resume", "--out", str(cut)]) == 0
    run = json.loads((cut / "envelope.json").read_text())["run"]
    assert run["rollouts_from_cache"] == finished and run["rollouts_run"] == total - finished
    assert _numbers(cut / "envelope.json") == _numbers(full / "envelope.json")


@pytest.mark.parametrize("args, message", [
    (["--rows", "pc_fly"], "unknown row"),
    (["--directions", "up"], "unknown push direction"),
    (["--limits", "wind"], "unknown limit family"),
    (["--envelope-seeds", "2", "--need", "3"], "need must be in"),
    (["--ray-address", "127.0.0.1:6379"], "needs --backend ray"),
])
def test_bad_envelope_input_is_refused_naming_it(args, message, tmp_path, capsys):
    from quad_env.eval.cli import main as quad_eval

    assert quad_eval(["--experiment", "envelope", *args, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_an_unknown_backend_is_refused_by_the_parser(tmp_path, capsys):
    from quad_env.eval.cli import main as quad_eval

    with pytest.raises(SystemExit):
        quad_eval(["--experiment", "envelope", "--backend", "slurm", "--out", str(tmp_path)])
    assert "invalid choice: 'slurm'" in capsys.readouterr().err


def test_an_unreachable_ray_address_fails_clearly_within_30_s(tmp_path, capsys):
    from quad_env.eval.cli import main as quad_eval

    t0 = time.perf_counter()
    code = quad_eval([*REDUCED, "--backend", "ray", "--ray-address", "10.255.255.1:6379", "--out", str(tmp_path)])
    assert code == 2 and time.perf_counter() - t0 < 30
    assert "cannot reach the Ray cluster at '10.255.255.1:6379'" in capsys.readouterr().err


def test_a_ray_address_where_something_other_than_a_ray_head_listens_is_refused_at_once_naming_it():
    """A port that opens but is no Ray GCS (here a plain HTTP server; on some networks a proxy that answers 404 to
    every address) is refused by the GCS probe, not after Ray's retries."""
    import http.server
    import threading

    from quad_env.eval.envelope.backends import check_ray_address

    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    address = f"127.0.0.1:{server.server_address[1]}"
    try:
        t0 = time.perf_counter()
        with pytest.raises(ValueError, match=rf"cannot reach the Ray cluster at '{address}': no Ray GCS answers there"):
            check_ray_address(address, timeout_s=5.0)
        assert time.perf_counter() - t0 < 10
    finally:
        server.shutdown()
        server.server_close()


@pytest.mark.slow
def test_the_ray_address_probe_lets_a_running_ray_head_through():
    """The GCS probe must not refuse a real head (`ray start --head`, whatever its token settings)."""
    import os
    import shutil
    import socket
    import tempfile
    from pathlib import Path

    from quad_env.eval.envelope.backends import check_ray_address

    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent))
    with socket.socket() as s:  # a free port for the head's GCS
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ray_tmp = tempfile.mkdtemp(prefix="ray")  # short: Ray's socket paths must fit AF_UNIX's 107 characters
    env = {**os.environ, "RAY_TMPDIR": ray_tmp}
    subprocess.run([ray_cli, "start", "--head", "--port", str(port), "--num-cpus", "1", "--include-dashboard", "false"],
                   check=True, capture_output=True, timeout=120, env=env)
    try:
        check_ray_address(f"127.0.0.1:{port}")
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120, env=env)
        shutil.rmtree(ray_tmp, ignore_errors=True)
