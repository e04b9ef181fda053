"""Several envs per worker process (training/grouped_vec_env.py): the same envs, seeds, auto-resets and training as
SB3's one env per process; only the number of processes and messages differs."""

from __future__ import annotations

import json
import time

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv  # noqa: E402

from training.grouped_vec_env import GroupedSubprocVecEnv, check_envs_per_worker, worker_processes  # noqa: E402
from training.timing import StepTimer, StepTimes, time_split  # noqa: E402


class _Dice(gym.Env):
    """Observations drawn from the env's own seeded generator; episodes end (terminated or truncated, by the draw)
    after 2-4 steps, so that auto-resets come often and at different rounds in different envs."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (3,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.k, self.length = 0, int(self.np_random.integers(2, 5))
        return self.np_random.normal(size=3).astype(np.float32), {"length": self.length, "options": options}

    def step(self, action):
        self.k += 1
        obs = (self.np_random.normal(size=3) + float(np.sum(action))).astype(np.float32)
        end = self.k >= self.length
        truncated = end and bool(self.np_random.integers(2))
        return obs, float(obs[0]), end and not truncated, truncated, {"k": self.k}

    def ping(self, x):
        return (self.length, x)


def _pair(n_envs: int, k: int, seed: int = 3):
    grouped = make_vec_env(_Dice, n_envs=n_envs, seed=seed, vec_env_cls=GroupedSubprocVecEnv,
                           vec_env_kwargs={"envs_per_worker": k, "spin_s": 0.01})
    plain = make_vec_env(_Dice, n_envs=n_envs, seed=seed, vec_env_cls=SubprocVecEnv)
    return grouped, plain


def test_envs_two_to_a_process_step_reset_and_auto_reset_exactly_like_sb3s_one_env_per_process():
    grouped, plain = _pair(4, 2)
    rng = np.random.default_rng(0)
    ends = 0
    try:
        assert len(grouped.processes) == 2 and len(plain.processes) == 4
        assert np.array_equal(grouped.reset(), plain.reset())
        assert grouped.reset_infos == plain.reset_infos
        for _ in range(30):
            a = rng.uniform(-1, 1, (4, 2)).astype(np.float32)
            (o1, r1, d1, i1), (o2, r2, d2, i2) = grouped.step(a), plain.step(a)
            assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
            for x, y in zip(i1, i2, strict=True):
                assert x.keys() == y.keys() and x["TimeLimit.truncated"] == y["TimeLimit.truncated"]
                if "terminal_observation" in x:
                    ends += 1
                    assert np.array_equal(x["terminal_observation"], y["terminal_observation"])
            assert grouped.reset_infos == plain.reset_infos
        assert ends > 25  # auto-resets in every env, at different rounds
        grouped.set_options({"level": 2})  # a reset's options reach every env, as SB3's
        plain.set_options({"level": 2})
        assert np.array_equal(grouped.reset(), plain.reset()) and grouped.reset_infos == plain.reset_infos
    finally:
        grouped.close()
        plain.close()


def test_sb3s_env_queries_reach_the_asked_envs_in_their_processes_and_answer_in_the_order_asked():
    grouped, plain = _pair(4, 2)
    try:
        grouped.reset()
        plain.reset()
        assert grouped.get_attr("length", [3, 0, 2]) == plain.get_attr("length", [3, 0, 2])
        assert grouped.env_method("ping", 7, indices=[1, 2]) == plain.env_method("ping", 7, indices=[1, 2])
        grouped.set_attr("tag", "x", [2])
        assert grouped.get_attr("tag", [2]) == ["x"]
        assert grouped.env_is_wrapped(gym.Wrapper) == plain.env_is_wrapped(gym.Wrapper)
        assert grouped.has_attr("ping") and not grouped.has_attr("no_such_attribute")
    finally:
        grouped.close()
        plain.close()


def test_envs_per_worker_must_be_a_whole_number_that_divides_n_envs():
    assert check_envs_per_worker(4, 2) == 2 and worker_processes(4, 2) == 2 and worker_processes(1, 1) == 0
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="envs_per_worker must be an integer >= 1"):
            check_envs_per_worker(4, bad)
    with pytest.raises(ValueError, match="envs_per_worker 3 must divide n_envs 4"):
        check_envs_per_worker(4, 3)


def test_quad_train_refuses_envs_per_worker_that_does_not_divide_n_envs(capsys):
    from training.train_cli import main

    assert main(["--n-envs", "4", "--envs-per-worker", "3", "--timesteps", "8", "--no-progress"]) == 2
    assert "envs_per_worker 3 must divide n_envs 4" in capsys.readouterr().err


class _Sleepy(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, step_s: float) -> None:
        self.step_s = step_s

    def reset(self, seed=None, options=None):
        return np.zeros(1, np.float32), {}

    def step(self, action):
        time.sleep(self.step_s)
        return np.zeros(1, np.float32), 0.0, False, False, {}


class _TwoToAWorker(DummyVecEnv):
    """Four envs reported as two workers of two (the accounting only reads ``envs_per_worker``)."""

    envs_per_worker = 2


def test_a_round_lasts_as_long_as_the_worker_whose_envs_together_take_longest():
    venv = StepTimes(_TwoToAWorker([lambda s=s: StepTimer(_Sleepy(s)) for s in (0.001, 0.001, 0.004, 0.004)]))
    venv.reset()
    for _ in range(10):
        venv.step(np.zeros((4, 1), np.float32))
    fast, slow = venv.worker_s
    assert venv.worker_s == pytest.approx(venv.env_s.reshape(2, 2).sum(axis=1), rel=1e-12)
    assert fast >= 0.02 and slow >= 0.08 and venv.round_max_s == pytest.approx(slow, rel=1e-12)
    split = time_split(learn_s=venv.wait_s + 0.5, rollout_s=venv.wait_s + 0.2, steps=venv)
    assert split["envs_per_worker"] == 2
    assert split["env_compute_s"] == pytest.approx((fast + slow) / 2)  # the workers' mean, not the envs'
    assert split["lockstep_idle_s"] == pytest.approx(slow - (fast + slow) / 2)


def test_a_run_with_two_envs_to_a_process_trains_the_same_weights_as_one_env_to_a_process(tmp_path):
    from training.train import train

    runs = {}
    for k in (1, 2):
        out = train("velocity", "ppo", 64, 4, tmp_path / f"k{k}", seed=0, progress=False, checkpoint_every=100_000,
                    eval_every=100_000, gait="trot", n_steps=16, envs_per_worker=k)
        runs[k] = json.loads((out / "run.json").read_text())
    assert runs[1]["metrics"] == runs[2]["metrics"]  # Σ|θ| of the trained policy among them
    assert (runs[1]["worker_processes"], runs[2]["worker_processes"]) == (4, 2)
    assert runs[2]["envs_per_worker"] == runs[2]["time_split_s"]["envs_per_worker"] == 2
    assert runs[2]["time_split_s"]["rounds"] == 16 and runs[2]["vec_env_steps_per_s"] > 0


def test_vector_env_layouts_parse_as_processes_by_envs_and_anything_else_is_refused_by_name(capsys):
    from training.train_cli import main
    from training.vec_bench import parse_layouts

    assert parse_layouts("2x1, 2x2,1X4") == [(2, 1), (2, 2), (1, 4)]
    for bad in ("2", "2x", "0x2", "2x-1", "axb", "2x2x2"):
        with pytest.raises(ValueError, match="expected PxK"):
            parse_layouts(bad)
    with pytest.raises(ValueError, match="twice"):
        parse_layouts("2x1,2x1")
    assert main(["--bench-vec-envs", "2x", "--gait", "trot", "--task", "velocity"]) == 2
    assert "'2x': expected PxK" in capsys.readouterr().err


def test_the_vector_env_bench_times_every_layout_against_one_env_in_the_same_rounds(tmp_path, capsys):
    from training.train_cli import main

    assert main(["--bench-vec-envs", "1x1,1x2", "--gait", "trot", "--task", "velocity", "--bench-seconds", "0.05",
                 "--bench-repeats", "2", "--out", str(tmp_path)]) == 0
    bench = json.loads((tmp_path / "vec_bench.json").read_text())
    assert bench["ppo_initial_action_std"] == pytest.approx(np.exp(-1.0))  # velocity.json's log_std_init
    for kind in ("zero_action", "ppo_initial_noise"):
        section = bench["layouts"][kind]
        assert section["one_env_steps_per_s"] > 0 and section["independent_processes"] == 1  # the most workers asked
        assert section["independent_steps_per_s_median"] > 0
        for key, envs in (("1x1", 1), ("1x2", 2)):
            row = section[key]
            assert row["n_envs"] == envs and len(row["steps_per_s"]) == 2 and row["over_one_env_median"] > 0
            assert row["over_independent_median"] > 0
            lo, hi = row["over_one_env_range"]
            assert lo <= row["over_one_env_median"] <= hi
    assert "1x2 (2 envs in 1 process)" in capsys.readouterr().out
