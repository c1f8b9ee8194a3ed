"""The progress bar: only on a terminal, only after the delay, at most every interval, cheap per
step, erased at the end; wired into `blockrun run` (and silenced by --quiet).

A fake clock drives the bar, so nothing here sleeps or measures time."""
from __future__ import annotations

import io
from pathlib import Path

import pytest

from blockrun.engine import compile, load
from blockrun.engine.output import progress as progress_mod
from blockrun.engine.app.cli import main
from blockrun.engine.backends.fused import FusedSimulation
from blockrun.engine.output.progress import ProgressBar, progress_for

ROOT = Path(__file__).resolve().parents[2]
MASS = ROOT / "diagrams" / "mass_spring.yaml"


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


class Clock:
    """Time advances by `per_step` seconds each simulated step; counts how often it is read."""

    def __init__(self, per_step: float) -> None:
        self.per_step, self.k, self.reads = per_step, 0, 0

    def __call__(self) -> float:
        self.reads += 1
        return self.k * self.per_step


def drive(bar: ProgressBar, clock: Clock, end: int) -> None:
    for k in range(1, end + 1):
        clock.k = k
        bar(k, end)


def test_the_line_shows_progress_simulated_time_rate_and_eta():
    bar = ProgressBar(FakeTTY(), 1e-3, clock=lambda: 0.0)
    assert bar.line(12500, 25000, 5000.0) == "[############------------]  50%  t = 12.5 / 25 s  5,000 steps/s  ETA 0:02"
    assert bar.line(0, 25000, 0.0).endswith("0%  t = 0 / 25 s  0 steps/s  ETA ?")
    assert bar.line(100, 3_600_100, 1.0).endswith("ETA 1000:00:00")
    assert bar.line(25000, 25000, 1e6).startswith("[" + "#" * 24 + "] 100%")


def test_nothing_is_drawn_before_the_delay():
    stream, clock = FakeTTY(), Clock(1e-4)            # 10,000 steps/s: 5,000 steps = 0.5 s
    bar = ProgressBar(stream, 1e-3, clock=clock)
    drive(bar, clock, 5000)
    assert stream.getvalue() == "" and bar.draws == 0
    bar.close()
    assert stream.getvalue() == ""                      # nothing to erase


def test_redraws_at_most_every_interval_and_reads_the_clock_rarely():
    stream, clock = FakeTTY(), Clock(2e-4)            # 100,000 steps in 20 s of (fake) wall time
    bar = ProgressBar(stream, 1e-3, clock=clock)
    drive(bar, clock, 100_000)
    # drawn from t = 1 s to 20 s at most every 0.1 s, plus the final 100 % line
    assert 150 <= bar.draws <= 192
    assert stream.getvalue().count("\r") == bar.draws
    assert clock.reads < 1000                           # not once per step
    last = stream.getvalue().rsplit("\r", 1)[1]
    assert last.startswith("[" + "#" * 24 + "] 100%  t = 100 / 100 s  5,000 steps/s  ETA 0:00")


def test_close_erases_the_bar():
    stream, clock = FakeTTY(), Clock(1e-3)
    bar = ProgressBar(stream, 1e-3, clock=clock)
    drive(bar, clock, 3000)
    width = bar.width
    assert width > 0
    bar.close()
    assert stream.getvalue().endswith("\r" + " " * width + "\r")
    bar.close()                                         # twice is harmless
    assert stream.getvalue().count(" " * width + "\r") == 1


def test_a_shorter_line_overwrites_the_longer_one():
    stream = FakeTTY()
    bar = ProgressBar(stream, 1e-3, clock=lambda: 0.0)
    bar.draw(5, 10, 123456789.0)
    long = bar.width
    bar.draw(6, 10, 1.0)
    assert len(stream.getvalue().rsplit("\r", 1)[1]) == long


def test_only_on_a_terminal_and_never_when_quiet():
    assert progress_for(io.StringIO(), 1e-3) is None
    assert progress_for(FakeTTY(), 1e-3, quiet=True) is None
    assert isinstance(progress_for(FakeTTY(), 1e-3), ProgressBar)
    closed = io.StringIO()
    closed.close()
    assert progress_for(closed, 1e-3) is None            # a closed stream: no bar, no exception
    assert progress_for(object(), 1e-3) is None          # no isatty at all


def test_the_simulation_classes_drive_it_to_the_end():
    plan = compile(load(MASS), t_end=2.0)
    stream, clock = FakeTTY(), Clock(1e-3)
    bar = ProgressBar(stream, plan.dt, delay=0.0, clock=clock)

    def tick(k: int, end: int) -> None:
        clock.k = k
        bar(k, end)
    FusedSimulation(plan).run(progress=tick)
    assert stream.getvalue().rsplit("\r", 1)[1].startswith("[" + "#" * 24 + "] 100%  t = 2 / 2 s")


def tty_stderr(monkeypatch: pytest.MonkeyPatch) -> FakeTTY:
    """A terminal as stderr (set inside the test: capsys replaces sys.stderr when the test starts)."""
    stream = FakeTTY()
    monkeypatch.setattr("sys.stderr", stream)
    monkeypatch.setattr(progress_mod, "DELAY", 0.0)      # show the bar even for this short run
    return stream


def test_cli_run_shows_and_erases_the_bar_on_a_terminal(tmp_path, capsys, monkeypatch):
    tty = tty_stderr(monkeypatch)
    assert main([str(MASS), "--out", str(tmp_path)]) == 0
    err = tty.getvalue()
    assert "steps/s  ETA" in err and "100%  t = 10 / 10 s" in err
    assert err.endswith(" \r") and err.count("\n") == 0   # erased, nothing else written
    assert "wrote" in capsys.readouterr().out


def test_cli_quiet_shows_no_bar(tmp_path, capsys, monkeypatch):
    tty = tty_stderr(monkeypatch)
    assert main([str(MASS), "--out", str(tmp_path), "--quiet"]) == 0
    assert tty.getvalue() == ""
    assert capsys.readouterr().out == ""


def test_cli_shows_no_bar_when_stderr_is_not_a_terminal(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(progress_mod, "DELAY", 0.0)
    assert main([str(MASS), "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().err == ""
