"""Progress of one run on a terminal: a tqdm bar of simulated seconds, as an on-tick
callback (the bench has its own, per run: :mod:`usm_qp.bench.progress`).

The bar appears only on a terminal and only once the run has taken ``delay_s`` of wall
time (tqdm's ``delay``), so short runs, pipes, logs and CI print nothing. It is updated
at most every ``every_s`` simulated seconds: the time spent here is a callback's, left
out of the run's real-time factor anyway.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

DELAY_S = 3.0  # [s] wall time before the bar shows
EVERY_S = 0.5  # [s] simulated time between updates


class RunProgress:
    """On-tick callback: ``t`` of ``duration_s`` simulated seconds (never stops a run)."""

    name = "progress"

    def __init__(self, duration_s: float, label: str = "run", stream=None, *,
                 delay_s: float = DELAY_S, every_s: float = EVERY_S):
        self.stream = stream or sys.stderr
        self.shown, self.last, self.every_s = 0.0, 0.0, every_s
        self.bar = None
        if getattr(self.stream, "isatty", lambda: False)():
            self.bar = tqdm(total=round(duration_s, 3), file=self.stream, delay=delay_s,
                            desc=label, unit="s", dynamic_ncols=True,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f}"
                                       " s simulated [{elapsed}<{remaining}]")

    def __call__(self, tick) -> None:
        """Advance the bar to the tick's time."""
        self.last = tick.t
        if self.bar is not None and tick.t - self.shown >= self.every_s:
            self._advance(tick.t)

    def _advance(self, t: float) -> None:
        t = min(t, self.bar.total)  # float sums may pass the end by 1e-15 s
        self.bar.update(t - self.shown)
        self.shown = t

    def close(self) -> None:
        """End the bar at the last tick's time (a no-op off a terminal)."""
        if self.bar is not None:
            self._advance(self.last)
            self.bar.close()
