"""Compiled kernels for the per-tick hot paths (numba), and a clock they can read.

Every matrix of an IK tick is at most ~14 wide, so in numpy a tick is a few dozen calls
whose cost is their ~1 us call overhead, not their arithmetic (docs/benchmarks.md). The
resolutions' cascades and the collision step's broad phase and Jacobian rows therefore
run as numba ``@jit`` functions (LAPACK through numba's own bindings), one call per
tick or per level instead of one per matrix operation; each compiled cascade has a plain
numpy reference beside it (:mod:`usm_qp.resolutions.srmtp_reference`,
:mod:`usm_qp.resolutions.hqp_reference`).

Compiled code is cached on disk next to the modules (``__pycache__``, or
``NUMBA_CACHE_DIR``), so only the first run on a machine pays the compilation. The closed
loop compiles (or loads) every kernel it will call before its timed loop
(:func:`usm_qp.simulation.runner.run` warms the controller and the simulator up), under
:func:`compile_notice`, which prints one line while numba actually compiles, so neither
the real-time factor nor the controller timings of a first run count compilation; the
loop then runs under :func:`frozen_heap`, so that they do not count the garbage
collector walking what the compiler left behind either.
"""

from __future__ import annotations

import contextlib
import gc
import sys
import time

import numba
import numpy as np
from numba import types
from numba.core import event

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


class _FirstCompile(event.Listener):
    """Writes ``message`` once, when numba starts its first compilation (not on cache
    loads); remembers when, so the line can be completed with the time taken."""

    def __init__(self, message: str, stream):
        self.message, self.stream, self.started = message, stream, None

    def on_start(self, event) -> None:
        if self.started is None:
            self.started = time.perf_counter()
            self.stream.write(self.message)
            self.stream.flush()

    def on_end(self, event) -> None:
        pass


@contextlib.contextmanager
def compile_notice(message: str = "usm-qp: compiling the numerical kernels for this machine "
                                  "(first run only, cached for the next ones) ...",
                   stream=None):
    """Within the block, the first numba compilation writes ``message`` to ``stream``
    (stderr), completed with the seconds it all took when the block ends; nothing is
    written when every kernel comes from the cache."""
    listener = _FirstCompile(message, sys.stderr if stream is None else stream)
    try:
        with event.install_listener("numba:compile", listener):
            yield
    finally:
        if listener.started is not None:
            seconds = time.perf_counter() - listener.started
            listener.stream.write(f" done ({seconds:.1f} s)\n")
            listener.stream.flush()


@contextlib.contextmanager
def frozen_heap():
    """Within the block, the objects alive at its start are out of the cyclic garbage
    collector's sight (``gc.freeze``, after one full collection), and back in it at its
    end (``gc.unfreeze``).

    For a timed loop after a first compilation: numba's compiler leaves some 100 000
    objects behind (types, IR, libraries), and every full collection during the loop
    would walk them: on the README's main job a cold run's loop was a third slower than
    its warm twin's, and is as fast with the heap frozen (docs/benchmarks.md, first run
    on a new machine).
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
