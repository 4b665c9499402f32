"""Compiled kernels for the per-tick hot paths (numba), and a clock they can read.

Every matrix of an IK tick is at most ~14 wide, so in numpy a tick is a few dozen calls
whose cost is their ~1 us call overhead, not their arithmetic (docs/benchmarks.md). The
resolutions' cascades and the collision step's broad phase and Jacobian rows therefore
run as numba ``@jit`` functions (LAPACK through numba's own bindings), one call per
tick or per level instead of one per matrix operation; each compiled cascade has a plain
numpy reference beside it (:mod:`usm_qp.resolutions.srmtp_reference`,
:mod:`usm_qp.resolutions.hqp_reference`).

Compiled code is cached on disk next to the modules (``__pycache__``), so only the first
run on a machine pays the compilation (a few seconds per kernel module).
"""

from __future__ import annotations

import sys
import time

import numba
import numpy as np
from numba import types

jit = numba.njit(cache=True, nogil=True)  # decorator for every kernel

if sys.platform != "win32":
    _CLOCK = time.CLOCK_MONOTONIC
    _clock_gettime = types.ExternalFunction("clock_gettime",
                                            types.intc(types.intc, types.voidptr))

    @jit
    def monotonic() -> float:
        """Seconds on the monotonic clock (``time.monotonic``), readable inside a kernel."""
        timespec = np.empty(2, dtype=np.int64)  # a C struct timespec
        _clock_gettime(_CLOCK, timespec.ctypes)
        return timespec[0] + 1e-9 * timespec[1]
else:  # pragma: no cover - no clock_gettime: per-level times read 0

    @jit
    def monotonic() -> float:
        """0.0 (no clock_gettime on this platform)."""
        return 0.0
