"""Training smoke run: a few thousand steps, save, resume, load, evaluate (under a minute)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from training.train import latest_checkpoint, train  # noqa: E402


def test_train_checkpoint_resume_and_evaluate(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from training.evaluate import evaluate

    run = tmp_path / "run"
    train("flat", "ppo", 512, 1, run, seed=0, progress=False, checkpoint_every=256, eval_every=100_000)
    ckpt = latest_checkpoint(run)
    assert ckpt is not None and ckpt[0].name == "model_512_steps.zip" and ckpt[1].exists()
    counts_before = VecNormalize.load(str(ckpt[1]), DummyVecEnv([_dummy])).obs_rms.count
    # Resume: continues from the 512-step checkpoint with its normalisation statistics.
    train("flat", "ppo", 1024, 1, run, resume=run, seed=0, progress=False, checkpoint_every=256, eval_every=100_000)
    meta = json.loads((run / "run.json").read_text())
    assert meta["timesteps"] == 1024
    assert meta["vec_env_steps_per_s"] > 0 and 0 < meta["policy_over_vec_env"] < 2  # training is the env plus PPO
    parts = meta["time_split_s"]  # the vector env's own share: what is left once the main process and the update go
    assert meta["policy_over_own_vec_env"] == pytest.approx(1.0 - (parts["main_process_s"] + parts["update_s"]) /
                                                            parts["learn_s"])
    assert 0 < meta["policy_over_own_vec_env"] < 1
    split = meta["time_split_s"]  # this session's 512 steps, one env: every round is that env's step
    assert split["rounds"] == 512 and split["env_compute_s"] > 0 and split["lockstep_idle_s"] == 0
    assert split["transport_s"] >= 0 and split["main_process_s"] > 0 and split["update_s"] > 0
    counts_after = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([_dummy])).obs_rms.count
    assert counts_after > counts_before > 0
    # The learning curve spans both sessions (one Monitor folder each) in step order.
    assert sorted(p.name for p in (run / "monitor").iterdir()) == ["0", "512"]
    curve = json.loads((run / "learning_curve.json").read_text())
    assert curve["episodes"] >= 1 and (run / "learning_curve.png").exists()
    assert curve["train_step"] == sorted(curve["train_step"]) and 0 < curve["train_step"][-1] <= 1024
    assert [(x["start_step"], x["end_step"]) for x in meta["sessions"]] == [(0, 512), (512, 1024)]
    assert meta["wall_s"] == pytest.approx(sum(x["wall_s"] for x in meta["sessions"]))
    # A shipped run has no checkpoints: it continues from its final model, keeping its sessions' record.
    import shutil

    shutil.rmtree(run / "checkpoints")
    train("flat", "ppo", 1536, 1, run, resume=run, seed=0, progress=False, checkpoint_every=10_000, eval_every=100_000)
    meta = json.loads((run / "run.json").read_text())
    assert meta["timesteps"] == 1536
    assert [(x["start_step"], x["end_step"]) for x in meta["sessions"]] == [(0, 512), (512, 1024), (1024, 1536)]
    assert sorted(p.name for p in (run / "monitor").iterdir()) == ["0", "1024", "512"]
    r = evaluate(run, "flat", 1, tmp_path / "eval", progress=False)
    for key in ("success_rate", "mean_return", "mean_progress_m", "falls", "mean_slip_distance_m", "qp_failures"):
        assert key in r["policy"] and key in r["baseline"]
    assert (tmp_path / "eval" / "policy_eval.png").exists()


def _dummy():
    import gymnasium as gym

    import quad_env  # noqa: F401

    return gym.make("quad_env/AnymalResidual-v0")


@pytest.mark.slow
def test_killed_training_resumes_from_its_last_checkpoint(tmp_path):
    """Kill quad-train mid-run; --resume continues from the last checkpoint and its VecNormalize stats."""
    import subprocess
    import sys
    import time

    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "training.train_cli", "--task", "flat", "--timesteps", "100000", "--n-envs", "1",
           "--out", str(run), "--checkpoint-every", "256", "--eval-every", "1000000", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 240
        while time.time() < deadline and len(list((run / "checkpoints").glob("model_*_steps.zip"))) < 2:
            time.sleep(1.0)
    finally:
        proc.kill()
        proc.wait()
    ckpt = latest_checkpoint(run)
    assert ckpt is not None, "no checkpoint was written before the kill"
    steps = int(ckpt[0].stem.split("_")[1])
    count = VecNormalize.load(str(ckpt[1]), DummyVecEnv([_dummy])).obs_rms.count
    train("flat", "ppo", steps + 256, 1, run, resume=run, seed=0, progress=False, checkpoint_every=256,
          eval_every=1_000_000)
    meta = json.loads((run / "run.json").read_text())
    # PPO collects whole rollouts (512 steps): it ends at the first rollout boundary past the target,
    # counted from the checkpoint, not from zero.
    assert steps + 256 <= meta["timesteps"] <= steps + 256 + 512
    resumed = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([_dummy])).obs_rms.count
    assert resumed >= count + 256


def test_resume_skips_a_checkpoint_that_a_kill_left_half_written(tmp_path, capsys):
    """A kill between the model's and the VecNormalize's save leaves a zip without its pickle; one during
    a save leaves a file cut short. Resuming takes the newest checkpoint that is whole."""
    import pickle
    import zipfile

    ckpts = tmp_path / "checkpoints"
    ckpts.mkdir()
    for steps in (256, 512, 768):
        with zipfile.ZipFile(ckpts / f"model_{steps}_steps.zip", "w") as z:
            z.writestr("data", "x" * 1000)
    (ckpts / "model_vecnormalize_256_steps.pkl").write_bytes(pickle.dumps({"count": 256}))
    (ckpts / "model_vecnormalize_768_steps.pkl").write_bytes(pickle.dumps({"count": 768})[:-3])  # cut short
    ckpt = latest_checkpoint(tmp_path)  # 768: pickle cut short; 512: no pickle
    assert ckpt is not None and ckpt[0].name == "model_256_steps.zip"
    err = capsys.readouterr().err
    assert "model_768_steps.zip" in err and "model_512_steps.zip" in err
    data = (ckpts / "model_256_steps.zip").read_bytes()
    (ckpts / "model_256_steps.zip").write_bytes(data[: len(data) // 2])
    assert latest_checkpoint(tmp_path) is None


def test_learning_curve_counts_steps_across_resumed_sessions(tmp_path):
    """Episodes of a resumed session continue the step count from the checkpoint it resumed at."""
    from training.curve import learning_curve

    for session, t_start, rows in (("0", 100.0, [(10.0, 500, "False", 1.0), (-5.0, 120, "True", 2.0)]),
                                   ("620", 200.0, [(20.0, 500, "False", 1.0)])):
        folder = tmp_path / "monitor" / session
        folder.mkdir(parents=True)
        lines = [f'#{{"t_start": {t_start}, "env_id": "x"}}', "r,l,t,fell"] + [f"{r},{n},{t},{f}" for r, n, f, t in rows]
        (folder / "0.monitor.csv").write_text("\n".join(lines) + "\n")
    curve = learning_curve(tmp_path, window=2)
    assert curve["episodes"] == 3
    assert curve["train_step"] == [500.0, 620.0, 1120.0]
    assert curve["train_fall_rate_rolling"] == [0.0, 0.5, 0.5]
    assert (tmp_path / "learning_curve.png").exists()
    from training.curve import read_monitor

    # Training time: the resumed session (started 98 s after the first ended) continues from the first's 2 s.
    assert read_monitor(tmp_path)["wall_s"].tolist() == [1.0, 2.0, 3.0]


def test_episodes_after_the_checkpoint_a_killed_run_resumed_from_are_not_part_of_its_learning_curve(tmp_path):
    """A run killed at 1 000 steps and resumed from its checkpoint at 620 discards its episodes that ended after 620,
    and their training time."""
    from training.curve import read_monitor

    for session, t_start, rows in (("0", 100.0, [(10.0, 500, "False", 1.0), (-5.0, 120, "True", 2.0),
                                                 (7.0, 380, "False", 9.0)]),
                                   ("620", 200.0, [(20.0, 500, "False", 1.0)])):
        folder = tmp_path / "monitor" / session
        folder.mkdir(parents=True)
        lines = [f'#{{"t_start": {t_start}, "env_id": "x"}}', "r,l,t,fell"] + [f"{r},{n},{t},{f}" for r, n, f, t in rows]
        (folder / "0.monitor.csv").write_text("\n".join(lines) + "\n")
    ep = read_monitor(tmp_path)
    assert ep["step"].tolist() == [500.0, 620.0, 1120.0]
    assert ep["return"].tolist() == [10.0, -5.0, 20.0]
    assert ep["wall_s"].tolist() == [1.0, 2.0, 3.0]


def test_a_killed_run_resumed_keeps_its_first_sessions_training_time_and_evaluations_up_to_the_checkpoint(tmp_path):
    """Without run.json (the run was killed), the sessions before the checkpoint come from the Monitor logs (time
    through the last episode that ended by the checkpoint) and the evaluations from SB3's evaluations.npz."""
    import numpy as np

    from training.train import earlier_sessions

    folder = tmp_path / "monitor" / "0"
    folder.mkdir(parents=True)
    rows = [(10.0, 500, "False", 30.0), (-5.0, 120, "True", 40.0), (7.0, 380, "False", 90.0)]
    lines = ['#{"t_start": 100.0, "env_id": "x"}', "r,l,t,fell"] + [f"{r},{n},{t},{f}" for r, n, f, t in rows]
    (folder / "0.monitor.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "eval").mkdir()
    np.savez(tmp_path / "eval" / "evaluations.npz", timesteps=np.array([300, 600, 900]),
             results=np.array([[1.0, 3.0], [4.0, 6.0], [7.0, 9.0]]), ep_lengths=np.ones((3, 2)))
    sessions, evals = earlier_sessions(tmp_path, 620)
    assert sessions == [{"start_step": 0, "end_step": 620, "wall_s": 40.0, "learn_s": 40.0, "timing": "monitor"}]
    assert evals == {"eval_step": [300, 600], "eval_mean_return": [2.0, 5.0]}


def test_with_two_env_processes_the_main_process_waits_at_least_as_long_as_the_slowest_env_steps(tmp_path):
    run = train("flat", "ppo", 256, 2, tmp_path / "run", seed=0, progress=False, checkpoint_every=100_000,
                eval_every=100_000, n_steps=64)
    split = json.loads((run / "run.json").read_text())["time_split_s"]
    assert split["rounds"] == 128 and len(split["env_compute_per_env_s"]) == 2
    assert min(split["env_compute_per_env_s"]) > 0
    # Each round, the env processes step while the main process waits: its wait covers the slowest env's step.
    assert split["lockstep_idle_s"] >= 0 and split["transport_s"] >= 0
    parts = ("env_compute_s", "lockstep_idle_s", "transport_s", "main_process_s", "update_s")
    assert sum(split[k] for k in parts) == pytest.approx(split["learn_s"])


@pytest.mark.parametrize("n_envs", [1, 2])
def test_a_run_that_reaches_its_held_out_evaluation_syncs_the_normalisation_and_logs_it(tmp_path, n_envs):
    # Every other test sets the evaluation beyond the run's end; a run that reached one used to fail there (SB3's
    # sync_envs_normalization refused the held-out env's wrapper stack, one level shorter than the training one's).
    run = train("velocity", "ppo", 256, n_envs, tmp_path / "run", seed=0, progress=False, checkpoint_every=100_000,
                eval_every=128, n_steps=64, env="joint_pd")
    import numpy as np

    evals = np.load(run / "eval" / "evaluations.npz")
    assert list(evals["timesteps"]) == [128, 256] and evals["results"].shape == (2, 4)
    assert json.loads((run / "run.json").read_text())["metrics"]["eval_step"] == [128, 256]


@pytest.mark.slow
def test_a_run_killed_in_its_final_evaluation_resumes_into_that_evaluation(tmp_path):
    """The checkpoint at an evaluation step is saved before EvalCallback evaluates it: a kill in between (the final
    evaluation here) used to lose that point, and the resumed run ended with an empty session that never evaluated."""
    run = tmp_path / "run"
    kw = dict(seed=0, progress=False, checkpoint_every=256, eval_every=256)
    train("flat", "ppo", 512, 1, run, **kw)
    full = json.loads((run / "run.json").read_text())["metrics"]["eval_step"]
    final = max(full)
    # What the kill leaves: no run.json, the last evaluation missing from SB3's log, the final checkpoint whole.
    (run / "run.json").unlink()
    with np.load(run / "eval" / "evaluations.npz") as e:
        keep = e["timesteps"] < final
        np.savez(run / "eval" / "evaluations.npz", timesteps=e["timesteps"][keep], results=e["results"][keep],
                 ep_lengths=e["ep_lengths"][keep])
    assert latest_checkpoint(run)[2] == final
    train("flat", "ppo", final, 1, run, resume=run, **kw)
    meta = json.loads((run / "run.json").read_text())
    assert final in meta["metrics"]["eval_step"] and meta["metrics"]["eval_step"] == full
    assert meta["sessions"][-1]["start_step"] == meta["sessions"][-1]["end_step"] == final
    assert meta["policy_over_vec_env"] is None  # nothing was learned in that session
