"""Which proxsuite build the controllers use: the SSE2 one, so that a seed gives the same bits every run.

proxsuite ships three builds (SSE2, AVX2, AVX-512) and its package ``__init__`` loads the widest one
the CPU supports. The wide builds' Eigen kernels peel a number of leading elements that depends on
an array's address modulo the vector width (32 or 64 bytes), and the heap only guarantees 16: the
same QP, solved in two processes, differed in the last bits (measured: 5 runs of a 3 s walk gave 5
different JSON files with AVX-512 and with AVX2, 5 identical ones with SSE2). On the controllers'
12-variable QPs the SSE2 build is as fast (the solve is a few µs of call overhead).

The choice is made by answering proxsuite's CPU check with "no AVX" before its first import. Set
``QUAD_PROXSUITE_SIMD=1`` to let proxsuite pick its widest build (faster on large QPs, not bitwise
reproducible). If proxsuite was imported before this module, its choice stands and a warning says so.
"""

from __future__ import annotations

import logging
import os
import sys
import types

log = logging.getLogger(__name__)

_ALLOW_SIMD = os.environ.get("QUAD_PROXSUITE_SIMD", "0") == "1"

if "proxsuite" not in sys.modules and not _ALLOW_SIMD:
    _probe = types.ModuleType("proxsuite.instructionset")
    _probe.has_AVX512F = lambda: False  # type: ignore[attr-defined]
    _probe.has_AVX2 = lambda: False  # type: ignore[attr-defined]
    sys.modules["proxsuite.instructionset"] = _probe
    try:
        import proxsuite
    finally:
        del sys.modules["proxsuite.instructionset"]
else:
    import proxsuite

BUILD = proxsuite._submodule.__name__.rsplit(".", 1)[-1]
"""The loaded build: ``proxsuite_pywrap`` (SSE2), ``proxsuite_pywrap_avx2`` or ``proxsuite_pywrap_avx512``."""

if BUILD != "proxsuite_pywrap" and not _ALLOW_SIMD:
    log.warning("proxsuite was imported before controllers and loaded %s: QP solutions may differ in the last "
                "bits between runs (import controllers first for bitwise reproducibility)", BUILD)

__all__ = ["BUILD", "proxsuite"]
