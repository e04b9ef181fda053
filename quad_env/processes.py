"""Worker processes that end with the process that started them.

The sweeps, the paper experiments and the seed runs hand work to spawn-started process pools. A ``kill`` (SIGTERM)
or a crash of the main process skips the pools' shutdown, and their workers went on with their rollouts or training
runs, holding the CPUs, until they finished. :func:`die_with_parent` (a pool's ``initializer``, with the parent's pid
from :func:`parent_args`) asks Linux to send the worker SIGTERM when its parent ends; elsewhere it does nothing.
"""

from __future__ import annotations

import ctypes
import os
import signal

PR_SET_PDEATHSIG = 1
"""prctl(2)'s option: the signal this process gets when its parent ends."""


def parent_args() -> tuple[int]:
    """``initargs`` for :func:`die_with_parent`: this process's pid."""
    return (os.getpid(),)


def die_with_parent(parent_pid: int) -> None:
    """Linux: this process gets SIGTERM when its parent ends; if the parent (pid ``parent_pid``) has already ended,
    this process ends now. Elsewhere (no ``libc.so.6``) nothing happens."""

    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:
        return
    libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
    if os.getppid() != parent_pid:  # the parent ended before prctl: nobody will signal
        os._exit(1)
