"""Spin-waiting vector-env workers (quad_env/envs/vector.py, training/vec_env.py): the same steps as the libraries' own
workers, only the wait differs."""

import multiprocessing as mp
import threading
import time

import numpy as np
import pytest

from quad_env.envs.vector import DEFAULT_SPIN_S, SpinningConnection, default_spin_s, spinning_async_worker


def test_a_spinning_connection_delivers_every_message_in_order_whether_it_arrives_during_or_after_the_spin():
    a, b = mp.Pipe()
    c = SpinningConnection(b, spin_s=0.02)

    def late_sender():
        for k, delay in enumerate((0.0, 0.005, 0.06)):  # inside the spin, inside it again, after it (blocking recv)
            time.sleep(delay)
            a.send(("step", k))

    t = threading.Thread(target=late_sender)
    t.start()
    assert [c.recv() for _ in range(3)] == [("step", 0), ("step", 1), ("step", 2)]
    t.join()
    c.send("reply")  # everything but recv is the connection's own
    assert a.recv() == "reply"


def test_spinning_is_off_where_envs_outnumber_the_cpus_and_bad_spin_times_are_refused():
    assert default_spin_s(2, cpus=2) == DEFAULT_SPIN_S
    assert default_spin_s(3, cpus=2) == 0.0
    for bad in (-0.01, float("nan")):
        with pytest.raises(ValueError, match="spin_s"):
            spinning_async_worker(bad)
        with pytest.raises(ValueError, match="spin_s"):
            SpinningConnection(mp.Pipe()[0], bad)


def _rollout(vec, actions):
    vec.reset(seed=3)
    out = []
    for a in actions:
        obs, reward, terminated, truncated, _ = vec.step(a)
        out.append((obs.copy(), reward.copy(), terminated.copy(), truncated.copy()))
    vec.close()
    return out


def test_gymnasium_async_envs_with_spinning_workers_step_exactly_like_gymnasiums_own_workers():
    import gymnasium as gym

    import quad_env  # noqa: F401
    from quad_env.envs.vector import make_vec

    kwargs = dict(gait="trot", task="velocity")
    probe = gym.make("quad_env/AnymalResidual-v0", **kwargs)
    rng = np.random.default_rng(0)
    actions = [rng.normal(0.0, 0.3, (2, *probe.action_space.shape)).astype(np.float32) for _ in range(25)]
    probe.close()
    spun = _rollout(make_vec("quad_env/AnymalResidual-v0", 2, spin_s=0.05, **kwargs), actions)
    plain = _rollout(make_vec("quad_env/AnymalResidual-v0", 2, spin_s=0.0, **kwargs), actions)
    for (o1, r1, te1, tr1), (o2, r2, te2, tr2) in zip(spun, plain, strict=True):
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert np.array_equal(te1, te2) and np.array_equal(tr1, tr2)


def test_sb3_subprocess_envs_with_spinning_workers_step_exactly_like_sb3s_own():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from training.train import make_env_fn
    from training.vec_env import SpinningSubprocVecEnv

    fn = make_env_fn("velocity", "residual", {"gait": "trot"})
    spun = make_vec_env(fn, n_envs=2, seed=5, vec_env_cls=SpinningSubprocVecEnv, vec_env_kwargs={"spin_s": 0.05})
    plain = make_vec_env(fn, n_envs=2, seed=5, vec_env_cls=SubprocVecEnv)
    assert spun.spin_s == 0.05
    rng = np.random.default_rng(1)
    try:
        assert np.array_equal(spun.reset(), plain.reset())
        for _ in range(25):
            a = rng.normal(0.0, 0.3, (2, *spun.action_space.shape)).astype(np.float32)
            (o1, r1, d1, _), (o2, r2, d2, _) = spun.step(a), plain.step(a)
            assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
    finally:
        spun.close()
        plain.close()
