"""The page section that benchmarks/micro.py writes: table, targets and what dominates.

``write_section`` replaces only the text between BEGIN and END in docs/benchmarks.md (or
the page's first top-level section, the first time), so other sections of the page stay.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

import numpy as np

BEGIN = "<!-- benchmarks/micro.py: begin -->"
END = "<!-- benchmarks/micro.py: end -->"


def table(rows) -> str:
    """The Markdown table: median tick, its solve part, ratio to the fastest pink case."""
    pink = [t for c, t, _ in rows if c.group == "pink"]
    ref = min(pink) if pink else None
    lines = ["| case | median per tick [us] | of which solve [us] | vs best pink |",
             "|---|---:|---:|---:|"]
    for case, t, solve in rows:
        ratio = f"{t / ref:.2f}x" if ref else "-"
        solve_us = f"{1e6 * solve:.1f}" if solve is not None else "-"
        lines.append(f"| {case.name} | {1e6 * t:.1f} | {solve_us} | {ratio} |")
    return "\n".join(lines)


def _best(rows, group):
    found = [(t, s, c) for c, t, s in rows if c.group == group]
    return min(found, key=lambda x: x[0]) if found else None


def targets(rows) -> str:
    """The targets of the IK tick and the collision step, read off the same run."""
    lines = []
    pink, hqp, srmtp = _best(rows, "pink"), _best(rows, "hqp"), _best(rows, "srmtp")
    coll, kin, rows_ = _best(rows, "collision"), _best(rows, "kinematics"), _best(rows, "rows")
    if pink and hqp:
        ratio = hqp[0] / pink[0]
        lines.append(f"- HQP tick <= 1.0x pink: best HQP ({hqp[2].name}) "
                     f"{1e6 * hqp[0]:.1f} us per tick vs {pink[2].name} {1e6 * pink[0]:.1f} us"
                     f" = {ratio:.2f}x: {'met' if ratio <= 1.0 else 'missed'}.")
    if srmtp:
        t, s, _ = srmtp
        lines.append(f"- SRMTP <= 50 us: the solve (Solution.time_s) {1e6 * s:.1f} us "
                     f"({'met' if s <= 50e-6 else 'missed'}); the full tick (kinematics + rows"
                     f" + solve) {1e6 * t:.1f} us ({'met' if t <= 50e-6 else 'missed'}).")
    if coll:
        lines.append(f"- Collision step <= 30 us: {1e6 * coll[0]:.1f} us "
                     f"({'met' if coll[0] <= 30e-6 else 'missed'}).")
    if kin and rows_ and hqp and srmtp:
        lines.append(
            f"- Where an IK tick goes: kinematics {1e6 * kin[0]:.1f} us (reused state), "
            f"kinematics + rows {1e6 * rows_[0]:.1f} us, HQP solve {1e6 * hqp[1]:.1f} us, "
            f"SRMTP solve {1e6 * srmtp[1]:.1f} us; the HQP tick costs "
            f"{1e6 * (hqp[0] - rows_[0] - hqp[1]):.1f} us more than kinematics + rows + "
            "solve timed apart (Solution bookkeeping, and more Python code per tick than "
            "stays hot in the CPU caches).")
    for name, group in (("SRMTP", "srmtp-reference"), ("HQP daqp", "hqp-reference")):
        ref, fast = _best(rows, group), srmtp if name == "SRMTP" else hqp
        if ref and fast:
            lines.append(f"- {name}, numpy reference vs compiled: solve {1e6 * ref[1]:.1f} us "
                         f"vs {1e6 * fast[1]:.1f} us ({ref[1] / fast[1]:.1f}x).")
    return "\n".join(lines)


MEASURED = (
    "**What is measured.** 'median per tick' is the whole tick `q -> zeta`: the kinematics "
    "(`robot.state(q, out=state)`, i.e. FK + every joint Jacobian, updated in place), "
    "evaluating the stack's rows (`Stack.evaluate`, which also checks every row's values "
    "once), and the resolution. 'of which solve' is the resolution's own time "
    "(`Solution.time_s`), without kinematics and row building; per-level diagnostics are "
    "computed only when `.levels` is read. The stack: collision-like inequalities (3 "
    "velocity-damper rows from the state, one of which blocks the end effector, so HQP "
    "solves a QP and SRMTP activates a row), end-effector position, rear position, "
    "posture. pink (`Configuration.update` + `solve_ik`) solves the same three equality "
    "tasks as one weighted QP (no collision rows, its default joint limits). 'fresh state "
    "+ stack rebuilt' is a tick that builds a new `robot.state(q)` (whose `createData` "
    "alone costs ~25 us) and a new Stack every tick. 'numpy reference' is the same "
    "resolution with `kernel=\"numpy\"`: the readable cascade the compiled one is tested "
    "equal to. The collision step is `World.distances(state, influence=1.0)` for 3 CAPs + "
    "9 module capsules against the 8 cylinders of `robots/scenes/course.xml`, from an "
    "already computed state, on the 20 configurations of `benchmarks/collision.py` (broad "
    "phase, Coal narrow phase, Jacobian rows).")

WHY = """## What dominates, and what was done about it

Every matrix here is at most 14 wide, so in numpy a tick is a few dozen calls whose cost
is their ~1 us call overhead, not their arithmetic (the 'numpy reference' rows above).
The hot paths therefore run compiled (numba, `usm_qp/jit.py`), each beside its numpy
reference:

- **SRMTP** (`usm_qp/resolutions/srmtp_kernel.py`, reference `srmtp_reference.py`): the
  whole eq. 3.5 cascade with the eq. 4.19 activation restart in one call. The augmented
  projectors are kept as matrices, N_k = N_(k-1) - R R^T with R an orthonormal basis of
  the row space of J_k N_(k-1), from a one-sided Jacobi SVD of the (14 x 3) transpose:
  ~1 us, where LAPACK's gesdd costs ~2 us of fixed overhead even on a 3 x 3.
- **HQP** (`hqp_kernel.py`, reference `hqp_reference.py`): a Python loop over the levels
  with one compiled call per level (`needs_qp`: the level's closed-form candidate, which
  closes it when feasible) and, for a level that needs its QP, `level_qp` (the QP's
  arrays), the back-end, and `accept`. The cascade's state is one named workspace (a
  numba structref) that the resolution keeps while stacks fit in it; the results are
  written into the tick's own `zeta` and `ranks` arrays, so no level returns arrays it
  does not need (boxing an array for Python costs ~0.3 us). Null-space bases: Householder
  QR of J^T (complete Q) and a Jacobi SVD of the small triangle. Every back-end answer is
  checked against its own constraints by a compiled loop (a NaN or infeasible answer is a
  failure, docs/solvers.md).
- **Rows**: `Stack.evaluate` packs every task's rows in one concatenation (J, then both
  bounds), checks their values in one compiled pass, and reuses last tick's layout
  (equality flags, level offsets) while every task returns as many rows as then.
  `TaskRows` checks shapes only (its values are checked with the stack's).
- **Collision step** (`usm_qp/collision/kernels.py`): the broad phase and the Jacobian
  rows run compiled; what is left is Coal's narrow phase (docs/collision.md,
  `benchmarks/collision_facts.py`).
- **Not used**: the eigenvalues of the Gram matrix J J^T (they square the condition
  number, so the rank cut at 1e-9 sigma_max cannot be read off them) and LAPACK's
  `dgelsy` (its rank cut is relative and estimated, unlike RANK_TOL * max(1, sigma_max)
  on singular values). The Jacobi and Householder routines are checked against numpy's
  SVD in tests/test_kernels.py."""


def machine() -> str:
    """The CPU, core count, Python and numpy of this run."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = f", load average {os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else ""
    return (f"{cpu}, {os.cpu_count()} logical cores (shared, noisy{load}), Python "
            f"{platform.python_version()}, numpy {np.__version__}")


def page(rows, ticks: int) -> str:
    """The whole section, title to regeneration command."""
    return ("# Micro benchmark: one IK tick\n\n"
            f"Median over {ticks} ticks per case, every case in the same run, taking turns "
            f"in 10 rounds, on {machine()}. Single-threaded BLAS is not forced; numbers "
            "move by +-10 % between runs on this machine, compare rows of one table only."
            f"\n\n{MEASURED}\n\n{table(rows)}\n\n## Targets, from this run\n\n"
            f"{targets(rows)}\n\n{WHY}\n\n"
            "Regenerate with:\n\n    .venv/bin/python benchmarks/micro.py\n")


def write_section(path: Path, section: str) -> None:
    """Replace this script's section of ``path`` (between BEGIN and END; the first time,
    the page's first top-level section), keeping the rest of the page."""
    old = path.read_text() if path.exists() else ""
    block = f"{BEGIN}\n{section}{END}\n"
    if BEGIN in old and END in old:
        head, rest = old.split(BEGIN, 1)
        tail = rest.split(END, 1)[1].lstrip("\n")
        new = head + block + ("\n" + tail if tail else "")
    else:
        lines = old.splitlines(keepends=True)
        cut = next((i for i, line in enumerate(lines) if i and line.startswith("# ")),
                   len(lines))
        new = block + ("\n" + "".join(lines[cut:]) if cut < len(lines) else "")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(new)
