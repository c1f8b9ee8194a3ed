"""The one run driver: what every backend's `run`, `step` and `check_finite` do.

A backend only advances and observes (the `Backend` protocol below). This module does the
rest, once, for every backend: chunks of steps, the NaN/Inf checks, locating a fault (by
replaying the faulty chunk step by step and doing the faulty step on the reference
interpreter, which names the block and port), recording, ``on_fault``, stop requests and
progress.

The checks are those of the reference interpreter, step by step: at step k the recorded row
(when k is recorded) and the continuous state x_k must be finite. A fault at step k raises
`SimulationFault` (``on_fault="stop"``) with the backend at step k and every row before it
recorded, or (``on_fault="warn"``) is counted in ``faults`` (the first kept in
``first_fault``) and the run goes on: the faulty step is done by the interpreter, whose numpy
arithmetic carries NaN/Inf on, and the backend takes its state over.
"""
from __future__ import annotations

from typing import Any, Callable, Protocol

import numpy as np

from ..plan.plan import Plan
from ..base.errors import SimulationFault
from ..plan.layout import State
from ..output.recording import Recording

#: What scalar generated code raises where numpy gives NaN/Inf (math.sqrt(-1), 1 / 0.0): the
#: step is then done by the reference interpreter.
STEP_ERRORS = (ArithmeticError, ValueError)

ON_FAULT = ("stop", "warn")


class Backend(Protocol):
    """What the driver needs of a backend. Rows are the plan's `record` signals at a step,
    flattened to floats: a table of rows is (rows, N, width)."""

    plan: Plan
    k: int            # the current step: t = k * dt
    CHUNK: int        # steps between checks, progress and stop polls

    def advance(self, stop: int, every: int, rows: list) -> None:
        """Step from k to `stop`, appending to `rows` (in any form `table` reads) the row of
        each step k with k % every == 0 (every <= 0: none). On an interrupt, k and the state
        must be those of the last row appended (or of the start). May raise STEP_ERRORS."""

    def table(self, rows: list) -> np.ndarray:
        """The rows `advance` appended, as a float array (rows, N, width)."""

    def record_row(self) -> np.ndarray:
        """The row of the current step (N, width). May raise STEP_ERRORS."""

    def state_finite(self) -> bool:
        """Whether the continuous state is free of NaN and Inf."""

    def get_state(self) -> State: ...

    def set_state(self, state: State) -> None: ...

    def snapshot(self) -> Any: ...

    def restore(self, snap: Any) -> None: ...

    def reference(self) -> Any:
        """The reference interpreter (`Simulation`) of the same plan, for locating a fault and
        doing a faulty step; the interpreter returns itself."""


class _Faults:
    """``on_fault``: raise the fault, or count it and keep the first."""

    def __init__(self, on_fault: str) -> None:
        if on_fault not in ON_FAULT:
            raise ValueError(f"on_fault must be 'stop' or 'warn', got {on_fault!r}")
        self.warn = on_fault == "warn"
        self.count = 0
        self.first: SimulationFault | None = None
        self.checked = -1   # the step whose state check is done already (the run's first row)

    def found(self, exc: SimulationFault) -> None:
        if not self.warn:
            raise exc
        self.count += 1
        if self.first is None:
            self.first = exc


class _Reference:
    """The reference interpreter, made once per run (on the first fault) and positioned where
    the backend is."""

    def __init__(self, sim: Any) -> None:
        self.sim = sim
        self._ref: Any = None

    def at(self) -> Any:
        """The interpreter at the backend's current step (the backend itself if it is one)."""
        if self._ref is None:
            self._ref = self.sim.reference()
        if self._ref is not self.sim:
            self._ref.set_state(self.sim.get_state())
        return self._ref

    def hand_back(self, ref: Any) -> None:
        """The backend takes over the state after the step the interpreter did for it."""
        if ref is not self.sim:
            self.sim.set_state(ref.get_state())


def _finite(table: np.ndarray) -> bool:
    """Every value of `table` finite: its sum, one pass without a table of flags (a NaN or an
    Inf carries through a sum, so a finite sum says every value is), looked at value by value
    only when the sum is not finite (a fault, or finite values that overflow it)."""
    with np.errstate(over="ignore", invalid="ignore"):
        total = np.sum(table)
    if np.isfinite(total):
        return True
    return bool(np.isfinite(table).all())


def _extend(rec: Recording, k0: int, every: int, table: np.ndarray, dt: float) -> None:
    """Record rows taken from step k0 on, at the steps with k % every == 0."""
    n = len(table)
    if n:
        first = k0 + (-k0) % every
        rec.extend([first * dt] if n == 1 else (first + every * np.arange(n)) * dt, table)


def run(sim: Backend, t_end: float | None = None, *, record_every: int = 1,
        recording: Recording | None = None, progress: Callable[[int, int], None] | None = None,
        stop: Callable[[], bool] | None = None, on_fault: str = "stop") -> Recording:
    """Step `sim` to `t_end` (default: the plan's), recording its plan's `record` signals at the
    start, at every step k with k % record_every == 0 and at the end; see the module docstring
    for faults. `progress(k, end)` is called and `stop()` polled after each chunk of
    `sim.CHUNK` steps; when `stop()` is true the run ends (recording that step)."""
    faults = _Faults(on_fault)
    plan = sim.plan
    end = plan.end_step(t_end)
    rec = recording if recording is not None else Recording(plan)
    every = max(1, int(record_every))
    ref = _Reference(sim)
    start = sim.k
    try:
        with np.errstate(all="ignore"):
            if start % every or start >= end:  # a row the chunks do not record
                _record_now(sim, rec, faults, ref)
            while sim.k < end:
                _chunk(sim, min(end, sim.k + sim.CHUNK), every, rec, faults, ref)
                if progress is not None:
                    progress(sim.k, end)
                if stop is not None and stop():
                    break
            if sim.k > start:
                _record_now(sim, rec, faults, ref)
    finally:
        sim.faults, sim.first_fault = faults.count, faults.first
    return rec


def _chunk(sim: Backend, target: int, every: int, rec: Recording, faults: _Faults, ref: _Reference) -> None:
    """Steps k .. target - 1 at full speed, checked at the end; replayed step by step if not clean."""
    k0, dt = sim.k, sim.plan.dt
    snap = sim.snapshot()
    rows: list = []
    try:
        sim.advance(target, every, rows)
        table = sim.table(rows)
        clean = _finite(table) and sim.state_finite()
    except STEP_ERRORS:
        clean = False
    except BaseException:  # an interrupt: keep every row recorded so far
        _extend(rec, k0, every, sim.table(rows), dt)
        raise
    if clean:
        _extend(rec, k0, every, table, dt)
        return
    sim.restore(snap)
    _replay(sim, target, every, rec, faults, ref)


def _replay(sim: Backend, target: int, every: int, rec: Recording, faults: _Faults, ref: _Reference) -> None:
    """Steps k .. target - 1 one at a time, each checked; a faulty one goes to the reference."""
    dt = sim.plan.dt
    while sim.k < target:
        k = sim.k
        saved = sim.snapshot()
        rows: list = []
        try:
            clean = faults.checked == k or sim.state_finite()
            if clean:
                sim.advance(k + 1, every, rows)
                table = sim.table(rows)
                clean = _finite(table)
        except STEP_ERRORS:
            clean = False
        if clean:
            _extend(rec, k, every, table, dt)
            continue
        sim.restore(saved)
        _reference_step(sim, every, rec, faults, ref)


def _reference_step(sim: Backend, every: int, rec: Recording, faults: _Faults, ref: _Reference) -> None:
    """Step k on the interpreter: check it (a fault is raised or counted), record its row, step."""
    r = ref.at()
    k = r.k
    if k % every == 0:
        _check_and_record(r, rec, faults)
    elif faults.checked != k and not r.state_finite():
        faults.found(r.fault())
    r.advance(k + 1, 0, [])
    ref.hand_back(r)


def _record_now(sim: Backend, rec: Recording, faults: _Faults, ref: _Reference) -> None:
    """Record the row of the current step, checked (on the reference if it is not clean)."""
    faults.checked = sim.k
    try:
        row = sim.record_row()
        clean = _finite(row) and sim.state_finite()
    except STEP_ERRORS:
        clean = False
    if clean:
        rec.extend([sim.k * sim.plan.dt], row[None])
        return
    _check_and_record(ref.at(), rec, faults)


def _check_and_record(r: Any, rec: Recording, faults: _Faults) -> None:
    row = r.record_row()
    if not (_finite(row) and r.state_finite()):
        faults.found(r.fault())
    rec.extend([r.k * r.plan.dt], row[None])


def step(sim: Backend, n: int) -> None:
    """Advance `n` steps (nothing recorded); then, if the state is NaN or Inf, raise the located
    `SimulationFault` (checked once, after the n steps). A step the backend cannot do (a math
    error of scalar code) is done by the reference interpreter."""
    if n <= 0:
        return
    target = sim.k + int(n)
    ref = _Reference(sim)
    with np.errstate(all="ignore"):
        snap = sim.snapshot()
        try:
            sim.advance(target, 0, [])
        except STEP_ERRORS:
            sim.restore(snap)
            while sim.k < target:
                saved = sim.snapshot()
                try:
                    sim.advance(sim.k + 1, 0, [])
                except STEP_ERRORS:
                    sim.restore(saved)
                    r = ref.at()
                    r.advance(r.k + 1, 0, [])
                    ref.hand_back(r)
    if not sim.state_finite():
        check_finite(sim)


def check_finite(sim: Backend) -> None:
    """Raise `SimulationFault` naming the first block/port whose value is NaN or Inf at the
    current step (every signal, then the state; located on the reference interpreter)."""
    with np.errstate(all="ignore"):
        exc = _Reference(sim).at().fault()
    if exc is not None:
        raise exc


class Driven:
    """`step`, `check_finite` and `run` of every backend: the driver does them (a backend class
    lists this mixin and implements the `Backend` protocol)."""

    faults = 0                                       # of the last `run` with on_fault="warn"
    first_fault: SimulationFault | None = None

    def step(self, n: int = 1) -> None:
        """Advance `n` steps of dt. If the state became NaN or Inf, raise the `SimulationFault`
        that names the block (and port) at the current time: the state is checked once after the
        n steps (cheap in a host loop); a NaN that reaches no state is found by `check_finite`
        or by `run`, which checks every recorded row too."""
        step(self, n)  # type: ignore[arg-type]

    def check_finite(self) -> None:
        """Raise `SimulationFault` naming the first block/port whose value is NaN or Inf."""
        check_finite(self)  # type: ignore[arg-type]

    def run(self, t_end: float | None = None, *, record_every: int = 1, recording: Recording | None = None,
            progress: Callable[[int, int], None] | None = None, stop: Callable[[], bool] | None = None,
            on_fault: str = "stop") -> Recording:
        """Step to `t_end` (default: the plan's) from the current time, recording the diagram's
        `record` signals every `record_every` steps (and at the start and the end). Numeric
        faults raise `SimulationFault`; what was recorded up to then stays in `recording`. With
        ``on_fault="warn"`` the run goes on instead: `faults` counts the checked steps that had a
        NaN/Inf and `first_fault` keeps the first one's `SimulationFault`. `progress(k, end)` is
        called and `stop` polled every `CHUNK` steps: when `stop` returns True the run ends early
        (after recording that step)."""
        return run(self, t_end, record_every=record_every, recording=recording,  # type: ignore[arg-type]
                   progress=progress, stop=stop, on_fault=on_fault)
