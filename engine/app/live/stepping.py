"""Stepping a backend in pieces with exactly one recording row per step: what the live runtime
does between host-input changes, and what `replay` repeats from a stick trace.

A backend's ``run(t_end)`` records the rows of its steps and the row at its end; `BoundaryRows`
holds that end row back, so that the next piece, which records the same step again with the
host inputs it really takes, replaces it.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from ...output.recording import Recording
from .sticks import StickTrace, apply_values


class BoundaryRows:
    """A `Recording` adapter for stepping in pieces: each `run(t_end)` of a backend records the
    rows of its steps and the row at its end; the next piece starts by recording that same step
    again, with the host inputs it really takes, and that row replaces the held one. So the
    recording has exactly one row per step, the one a single uninterrupted run would have."""

    def __init__(self, target: Recording) -> None:
        self.target = target
        self.n, self.width = target.n, target.width
        self._held: tuple[float, np.ndarray] | None = None   # (t, (N, C)) not yet passed on

    def append(self, t: float, row: list) -> None:
        n = self.n
        flat = (np.concatenate([np.asarray(v, dtype=float).reshape(n, -1) for v in row], axis=1)
                if row else np.zeros((n, 0)))
        self.extend([t], flat[None])

    def extend(self, times: Any, table: Any) -> None:
        times = np.asarray(times, dtype=float)
        if not len(times):
            return
        table = np.asarray(table, dtype=float).reshape(len(times), self.n, self.width)
        if self._held is not None and self._held[0] != times[0]:
            self.target.extend([self._held[0]], self._held[1][None])
        self._held = None
        if len(times) > 1:
            self.target.extend(times[:-1], table[:-1])
        self._held = (float(times[-1]), table[-1].copy())

    @property
    def last(self) -> tuple[float, np.ndarray] | None:
        """(t, values of instance 0) of the latest row (held or passed on)."""
        if self._held is not None:
            return self._held[0], self._held[1][0]
        row = self.target.last_row
        return None if row is None else (float(row[0]), row[1:])

    def flush(self) -> None:
        """Pass the held row on (at the end of a flight)."""
        if self._held is not None:
            self.target.extend([self._held[0]], self._held[1][None])
            self._held = None

    def __len__(self) -> int:
        return len(self.target) + (self._held is not None)


def advance(sim: Any, rows: BoundaryRows, k_to: int, progress: Callable[[int, int], None] | None = None,
            stop: Callable[[], bool] | None = None) -> None:
    """Step `sim` to step index `k_to` with its own `run`, recording through `rows`."""
    sim.run((k_to + 0.5) * sim.plan.dt, recording=rows, progress=progress, stop=stop)


def replay(sim: Any, trace: StickTrace, end: int, recording: Recording,
           progress: Callable[[int, int], None] | None = None, stop: Callable[[], bool] | None = None) -> None:
    """Step `sim` from step 0 to `end`, applying each row of `trace` before the step of its
    index, recording every step into `recording` (a `SimulationFault` propagates; what was
    recorded before it stays). The same pieces of the same API the live runtime uses.
    `progress(k, end)` as for a run; `stop()` true ends the replay early."""
    rows = BoundaryRows(recording)
    bar = None if progress is None else (lambda k, _: progress(k, end))
    try:
        advance(sim, rows, 0)
        marks = [k for k, _ in trace.rows] + [end]
        for (k, values), nxt in zip(trace.rows, marks[1:]):
            if k > end or (stop is not None and stop()):
                break
            apply_values(sim, trace.slots, values)
            advance(sim, rows, min(nxt, end), bar, stop)
    finally:
        rows.flush()
