"""Progress of a bench: a tqdm bar (runs done/total, elapsed, ETA) on a terminal, one
plain line per finished run otherwise (a log file, CI, a pipe).

The ETA weighs the runs by the simulated time they will cover (``BenchJob.simulated_s``),
not by their count: a bench mixes 20 s and 480 s runs.
"""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

from usm_qp.bench.jobs import BenchJob


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.0f} min" if seconds >= 90 else f"{seconds:.0f} s"


class Progress:
    """Report finished runs of ``jobs`` to ``stream`` (stderr by default)."""

    def __init__(self, jobs: list[BenchJob], stream=None):
        self.stream = stream or sys.stderr
        self.total, self.done = len(jobs), 0
        self.weight = {id(j): max(j.simulated_s, 1e-3) for j in jobs}
        self.work, self.work_done = sum(self.weight.values()), 0.0
        self.start = time.perf_counter()
        self.bar = None
        if getattr(self.stream, "isatty", lambda: False)():
            self.bar = tqdm(total=self.work, file=self.stream, dynamic_ncols=True,
                            desc="bench", bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                            "{postfix} [{elapsed}<{remaining}]", postfix=f"0/{self.total} runs")

    def eta_s(self) -> float | None:
        """Seconds left at the rate so far (simulated seconds per wall second)."""
        if self.work_done <= 0:
            return None
        elapsed = time.perf_counter() - self.start
        return elapsed * (self.work - self.work_done) / self.work_done

    def update(self, job: BenchJob, row: dict) -> None:
        """One more run finished, with this row."""
        self.done += 1
        weight = self.weight.get(id(job), 1.0)
        self.work_done += weight
        if self.bar is not None:
            self.bar.set_postfix_str(f"{self.done}/{self.total} runs, last {job.label}",
                                     refresh=False)
            self.bar.update(weight)
            return
        eta = self.eta_s()
        left = f", eta {_minutes(eta)}" if eta is not None and self.done < self.total else ""
        self.stream.write(f"[{self.done}/{self.total}] {job.label}: {row['status'][:80]} "
                          f"({row['wall_s']:.1f} s{left})\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar (a no-op for plain lines)."""
        if self.bar is not None:
            self.bar.close()
