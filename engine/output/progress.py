"""A progress bar for long runs, drawn on a terminal (stderr) and nowhere else.

`ProgressBar` is the ``progress=callable(k, end)`` that `Simulation.run` and
`FusedSimulation.run` call after every step. It must cost next to nothing per step: most
calls compare two integers and return; the clock is read only every `stride` steps (the
stride adapts to the measured step rate so that the clock is read a few times per redraw
interval), and the bar is redrawn at most every `interval` seconds, and only once the run
has taken `delay` seconds (short runs never show a bar).
"""
from __future__ import annotations

import time
from typing import Any, Callable, TextIO

#: A run shows its bar only after this many seconds (short runs stay silent).
DELAY = 1.0
#: Seconds between redraws (about 10 a second).
INTERVAL = 0.1
BAR_WIDTH = 24


def _clock_text(seconds: float) -> str:
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def is_tty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class ProgressBar:
    """``bar(k, end)``: step k of end done; the line shows simulated time, steps/s and the ETA."""

    def __init__(self, stream: TextIO, dt: float, *, start: int = 0, delay: float | None = None,
                 interval: float | None = None, clock: Callable[[], float] = time.perf_counter,
                 label: str = "") -> None:
        self.stream = stream
        self.label = label      # what runs, e.g. 'instance 3/12 ' in a sweep
        self.dt = float(dt)
        self.start = int(start)
        self.delay = DELAY if delay is None else float(delay)
        self.interval = INTERVAL if interval is None else float(interval)
        self.clock = clock
        self.t0 = clock()
        self.next_check = self.start + 16
        self.last_draw: float | None = None
        self.width = 0          # characters of the line last drawn (0: nothing on screen)
        self.draws = 0

    def __call__(self, k: int, end: int) -> None:
        if k < self.next_check and k < end:
            return
        now = self.clock()
        elapsed = now - self.t0
        done = k - self.start
        rate = done / elapsed if elapsed > 0 else 0.0
        # read the clock about four times per redraw interval
        self.next_check = k + max(1, int(rate * self.interval / 4))
        if elapsed < self.delay:
            return
        if self.last_draw is not None and now - self.last_draw < self.interval and k < end:
            return
        self.last_draw = now
        self.draw(k, end, rate)

    def line(self, k: int, end: int, rate: float) -> str:
        total = max(end - self.start, 1)
        frac = min(max((k - self.start) / total, 0.0), 1.0)
        filled = int(frac * BAR_WIDTH)
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        eta = _clock_text((end - k) / rate) if rate > 0 else "?"
        return (f"{self.label}[{bar}] {100 * frac:3.0f}%  t = {k * self.dt:.4g} / {end * self.dt:.4g} s  "
                f"{rate:,.0f} steps/s  ETA {eta}")

    def draw(self, k: int, end: int, rate: float) -> None:
        text = self.line(k, end, rate)
        pad = " " * max(0, self.width - len(text))
        self.stream.write("\r" + text + pad)
        self.stream.flush()
        self.width = len(text)
        self.draws += 1

    def close(self) -> None:
        """Erase the bar (the caller prints its own summary)."""
        if self.width:
            self.stream.write("\r" + " " * self.width + "\r")
            self.stream.flush()
            self.width = 0


def progress_for(stream: Any, dt: float, *, quiet: bool = False, start: int = 0,
                 label: str = "") -> ProgressBar | None:
    """A bar on `stream` when it is a terminal and the run is not quiet, else None."""
    if quiet or not is_tty(stream):
        return None
    return ProgressBar(stream, dt, start=start, label=label)
