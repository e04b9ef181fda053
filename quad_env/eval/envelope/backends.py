"""Where a sweep's rollouts run: ``local`` (this process, or a process pool over the machine's cores) or ``ray``
(every rollout a Ray task: ``ray.init()`` starts a local cluster, ``ray_address`` joins an existing one).

:class:`Runner` takes batches of specs and hands back results by spec key; every result is also written to the
cache as it arrives. Results do not depend on the backend, the worker count or the order of completion: each
rollout is a pure function of its spec.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import socket
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from quad_env.eval.envelope.cache import RolloutCache
from quad_env.eval.envelope.rollout import RolloutSpec, run_rollout
from quad_env.processes import die_with_parent, parent_args

BACKENDS = ("local", "ray")
RAY_CONNECT_TIMEOUT_S = 10.0


def _plain(value: Any) -> Any:
    """NumPy scalars and arrays as JSON's numbers and lists."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item"):
        return value.item()
    return value


def run_keyed(key: str) -> tuple[str, dict[str, Any]]:
    """The rollout of a spec key: (key, result as plain JSON values)."""
    logging.getLogger("controllers").setLevel(logging.ERROR)  # a sweep's QP fallbacks are counted, not printed
    return key, _plain(run_rollout(RolloutSpec.from_key(key)))


def check_ray_address(address: str, timeout_s: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Raise ``ValueError`` naming ``address`` unless a Ray head answers there within ``timeout_s`` (Ray's own
    connect retries for minutes on an unreachable head): a TCP connection opens, and for a GCS address (HOST:PORT) the
    GCS answers its ``GetClusterId`` call (a port that something else holds, such as a proxy answering HTTP 404, is
    refused here instead of in Ray's retries). ``auto`` and ``local`` are left to Ray; ``ray://`` (Ray Client) gets the
    TCP check only."""
    if address in ("auto", "local"):
        return
    client = address.startswith("ray://")
    target = address.split("://", 1)[-1]
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"--ray-address must be HOST:PORT or ray://HOST:PORT (or auto), got {address!r}")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as e:
        raise ValueError(f"cannot reach the Ray cluster at {address!r} within {timeout_s:g} s ({e})") from None
    if not client:
        reason = _gcs_answer(f"{host}:{port}", timeout_s)
        if reason is not None:
            raise ValueError(f"cannot reach the Ray cluster at {address!r}: no Ray GCS answers there within "
                             f"{timeout_s:g} s ({reason})")


def ray_init(workers: int, address: str | None = None):
    """Start Ray and return the ``ray`` module: a local cluster of ``workers`` CPUs, or (``address``) join a running
    one, checked first (:func:`check_ray_address`) so that an unreachable head is a ``ValueError`` naming it."""
    import ray

    if address is None:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        return ray
    check_ray_address(address)
    # Ray retries the head's GCS once a second for 20 s or more; a clear error comes sooner this way.
    os.environ.setdefault("RAY_gcs_server_port_wait_time_s", str(int(RAY_CONNECT_TIMEOUT_S)))
    try:
        ray.init(address=address, log_to_driver=False)
    except (ConnectionError, RuntimeError, TimeoutError) as e:
        reason = str(e).strip().splitlines()[-1][:200] if str(e).strip() else type(e).__name__
        raise ValueError(f"cannot reach the Ray cluster at {address!r}: {reason}") from None
    return ray


def _gcs_answer(target: str, timeout_s: float) -> str | None:
    """None if a Ray GCS at ``target`` answers ``NodeInfoGcsService.GetClusterId`` (an empty request) within
    ``timeout_s``, else the gRPC status that came back. A GCS with token authentication answers UNAUTHENTICATED
    without the token (Ray's ``ray.init`` brings it): that is a Ray head too. What is not: UNIMPLEMENTED (a server
    without the method, or an HTTP/2 proxy's 404), UNAVAILABLE (no HTTP/2 there) and DEADLINE_EXCEEDED (no answer)."""
    import grpc

    with grpc.insecure_channel(target) as channel:
        call = channel.unary_unary("/ray.rpc.NodeInfoGcsService/GetClusterId",
                                   request_serializer=None, response_deserializer=None)
        try:
            call(b"", timeout=timeout_s)
        except grpc.RpcError as e:
            if e.code() not in (grpc.StatusCode.UNIMPLEMENTED, grpc.StatusCode.UNAVAILABLE,
                                grpc.StatusCode.DEADLINE_EXCEEDED):
                return None
            details = (e.details() or "").strip().splitlines()
            return f"{e.code().name}: {details[0][:160] if details else 'no details'}"
    return None


class Runner:
    """Runs batches of rollouts on a backend; see the module docstring. Use as a context manager."""

    def __init__(self, backend: str, workers: int, cache: RolloutCache, ray_address: str | None = None,
                 progress=None) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if not (isinstance(workers, int) and workers >= 1):
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        if ray_address is not None and backend != "ray":
            raise ValueError("--ray-address needs --backend ray")
        self.backend, self.workers, self.cache = backend, workers, cache
        self.ray_address = ray_address
        self.progress = progress
        self.run_count = 0  # rollouts run by this runner (not taken from the cache)
        self._pool = None
        self._ray = None
        self._task = None

    def __enter__(self) -> Runner:
        if self.backend == "ray":
            self._ray = ray_init(self.workers, self.ray_address)
            self._task = self._ray.remote(run_keyed)
        elif self.workers > 1:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=die_with_parent, initargs=parent_args())
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
        if self._ray is not None:
            self._ray.shutdown()

    def run(self, specs: list[RolloutSpec]) -> dict[str, dict[str, Any]]:
        """Results of ``specs`` by key: from the cache, else run (each once, however often it is named)."""
        keys = list(dict.fromkeys(s.key for s in specs))
        todo = [k for k in keys if k not in self.cache]
        for key, result in self._results(todo):
            self.cache.add(key, result)
            self.run_count += 1
            if self.progress is not None:
                self.progress.update()
        return {k: self.cache.results[k] for k in keys}

    def _results(self, keys: list[str]):
        if not keys:
            return
        if self._ray is not None:
            pending = [self._task.remote(k) for k in keys]
            while pending:
                done, pending = self._ray.wait(pending, num_returns=1)
                yield self._ray.get(done[0])
        elif self._pool is not None:
            for future in as_completed([self._pool.submit(run_keyed, k) for k in keys]):
                yield future.result()
        else:
            for k in keys:
                yield run_keyed(k)
