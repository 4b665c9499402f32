"""usm_qp.jit around the timed loop: the compile notice is one line written only when numba
compiles, and the loop runs with the heap that was alive before it out of the garbage
collector's sight, back in it afterwards (also when the loop raises)."""

from __future__ import annotations

import gc
import io

import numba
import pytest

from usm_qp.jit import compile_notice, frozen_heap
from usm_qp.paths import TASKS_DIR
from usm_qp.scenarios import load_scenario, run_scenario


def test_frozen_heap_freezes_what_is_alive_and_unfreezes_after():
    kept = [[i] for i in range(1000)]  # tracked containers alive before the block
    assert gc.get_freeze_count() == 0
    with frozen_heap():
        frozen = gc.get_freeze_count()
        assert frozen >= len(kept)
        assert all(not any(o is k for o in gc.get_objects()) for k in kept[:3])  # not seen
    assert gc.get_freeze_count() == 0
    seen = {id(o) for o in gc.get_objects()}
    assert all(id(k) in seen for k in kept[:3])
    with pytest.raises(RuntimeError), frozen_heap():
        raise RuntimeError("the loop failed")
    assert gc.get_freeze_count() == 0


def test_a_run_loop_is_frozen_and_leaves_nothing_frozen():
    counts = []
    scenario = load_scenario(TASKS_DIR / "station_keeping.toml", duration_s=0.1)
    run_scenario(scenario, on_tick=lambda tick: counts.append(gc.get_freeze_count()))
    assert len(counts) == 10 and min(counts) > 0  # every tick ran frozen
    assert gc.get_freeze_count() == 0


def test_compile_notice_is_one_line_only_when_numba_compiles():
    @numba.njit  # a new function: its first call compiles
    def twice(x):
        return 2.0 * x

    stream = io.StringIO()
    with compile_notice("compiling ...", stream=stream):
        assert twice(1.5) == 3.0
    text = stream.getvalue()
    assert text.startswith("compiling ... done (") and text.count("\n") == 1
    stream = io.StringIO()
    with compile_notice("compiling ...", stream=stream):
        assert twice(2.0) == 4.0  # compiled already: nothing to say
    assert stream.getvalue() == ""
