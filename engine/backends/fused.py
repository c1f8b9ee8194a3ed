"""`FusedSimulation`: the `Simulation` API on generated straight-line step code.

Same behaviour as the reference interpreter (`blockrun.engine.backends.simulation`), much less
overhead per step. State is kept as flat lists of cells (floats for one instance, (N,)
arrays for a batch) in the plan's `StateLayout`, and converted to arrays only when asked for.
Runs, faults and ``on_fault`` are the run driver's (`blockrun.engine.backends.driver`): when a step
raises a math error (scalar code uses the math module, which raises where numpy returns
NaN/Inf) or produces a non-finite value, the driver does that step on the interpreter, which
reports the fault exactly as it would have, naming the first block and port.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from . import driver
from .simulation import Simulation
from ..model.block import NUMPY_DTYPES
from ..plan.codegen import FusedCode, generate
from ..plan.compiler import Plan
from ..base.errors import SimulationFault
from ..plan.layout import State, initial_state
from ..output.recording import Recording


class FusedSimulation:
    """Steps a `Plan` with fused generated code. API as `Simulation`."""

    backend = "fused"

    def __init__(self, plan: Plan, code: FusedCode | None = None) -> None:
        self.plan = plan
        self.code = code or generate(plan)
        self._width = sum(plan.signals[sid].size for _, sid in plan.record)  # cells of a row
        self.reset()

    # -- state ------------------------------------------------------------------------------------

    def _cells(self, arr: np.ndarray) -> list:
        """(N, m) array -> m cells."""
        arr = np.asarray(arr)
        if self.code.batch:
            return [np.array(arr[:, j]) for j in range(arr.shape[1])]
        return arr[0].tolist()

    def _array(self, cells: list, shape: tuple, dtype: Any = np.float64) -> np.ndarray:
        n = self.plan.n
        if not cells:
            return np.zeros((n, *shape), dtype=dtype)
        if self.code.batch:
            a = np.stack([np.broadcast_to(np.asarray(c), (n,)) for c in cells], axis=1)
        else:
            a = np.array([cells])
        return a.reshape((n, *shape)).astype(dtype, copy=False)

    def reset(self) -> None:
        self.set_state(initial_state(self.plan))

    @property
    def t(self) -> float:
        return self.k * self.plan.dt

    @property
    def x(self) -> np.ndarray:
        return self._array(list(self.X), (self.plan.nx,))

    def reference(self) -> Simulation:
        """A reference interpreter of the same plan (the backend protocol, driver.py)."""
        return Simulation(self.plan)

    def snapshot(self) -> tuple:
        return (self.k, tuple(self.X), tuple(self.XD), tuple(self.H), tuple(self.HOST))

    def restore(self, snap: tuple) -> None:
        self.k, X, XD, H, HOST = snap
        self.X, self.XD, self.H, self.HOST = list(X), list(XD), list(H), list(HOST)

    # -- host I/O ---------------------------------------------------------------------------------

    def set_input(self, name: str, value: Any) -> None:
        arr = self.plan.host_value(name, value)
        a, b = self.code.host_slices[name]
        self.HOST[a:b] = self._cells(arr.reshape(self.plan.n, -1))

    def _observe(self) -> tuple:
        with np.errstate(all="ignore"):
            return self.code.observe(self.t, self.k, self.X, self.XD, self.H, self.HOST)

    def _value(self, sid: int) -> Any:
        s = self.plan.signals[sid]
        cells = list(self._observe()[sid])
        dtype = NUMPY_DTYPES.get(s.dtype, np.float64)
        v = self._array(cells, s.shape, dtype)
        return v[0].copy() if self.plan.n == 1 else v

    def output(self, name: str) -> Any:
        """Value of a top-level Outport, or of a `record` column, at the current time (without
        the batch axis when N = 1)."""
        return self._value(self.plan.outport_id(name))

    def signal(self, name: str) -> Any:
        return self._value(self.plan.signal_id(name))

    # -- stepping -----------------------------------------------------------------------------------

    faults = 0                                # of the last `run` with on_fault="warn"
    first_fault: SimulationFault | None = None

    #: Steps between checks for NaN/Inf (a fault is then located exactly by replaying the chunk).
    CHUNK = 1000

    def step(self, n: int = 1) -> None:
        """Advance `n` steps of dt; a state that became NaN/Inf raises the located
        `SimulationFault` (checked once, after the n steps: see `Simulation.step`)."""
        driver.step(self, n)

    def check_finite(self) -> None:
        driver.check_finite(self)

    def run(self, t_end: float | None = None, *, record_every: int = 1,
            recording: Recording | None = None,
            progress: Callable[[int, int], None] | None = None,
            stop: Callable[[], bool] | None = None, on_fault: str = "stop") -> Recording:
        """Step to `t_end`, recording every `record_every` steps; API as `Simulation.run`
        (`progress` is called and `stop` polled after every chunk of `CHUNK` steps)."""
        return driver.run(self, t_end, record_every=record_every, recording=recording, progress=progress,
                          stop=stop, on_fault=on_fault)

    # -- the backend protocol (driver.py) ---------------------------------------------------------

    def advance(self, stop: int, every: int, rows: list) -> None:
        step, dt = self.code.step, self.plan.dt
        X, XD, H, HOST, k = self.X, self.XD, self.H, self.HOST, self.k
        try:
            if every <= 0:
                while k < stop:
                    X, _ = step(k * dt, k, X, XD, H, HOST)
                    k += 1
            else:
                while k < stop:
                    X, row = step(k * dt, k, X, XD, H, HOST)
                    if k % every == 0:
                        rows.append(row)
                    k += 1
        finally:
            self.X, self.k = list(X), k

    def table(self, rows: list) -> np.ndarray:
        n = self.plan.n
        if not rows:
            return np.zeros((0, n, self._width))
        if self.code.batch:
            width = len(rows[0])
            table = np.empty((len(rows), width, n))  # contiguous writes of each cell's N values
            for i, r in enumerate(rows):
                for j, c in enumerate(r):
                    table[i, j] = c
            return table.transpose(0, 2, 1)
        return np.asarray(rows, dtype=float).reshape(len(rows), 1, -1)

    def record_row(self) -> np.ndarray:
        row = self.code.record_now(self.t, self.k, self.X, self.XD, self.H, self.HOST)
        if self.code.batch:
            return self.table([row])[0]
        return np.array(row, dtype=float).reshape(1, -1)

    def state_finite(self) -> bool:
        cells = self.X
        if not cells:
            return True
        if self.code.batch:
            return all(np.isfinite(np.asarray(c, dtype=float)).all() for c in cells)
        total = float(sum(cells))
        return total - total == 0.0 or bool(np.isfinite(np.asarray(cells, dtype=float)).all())

    def get_state(self) -> State:
        return self.plan.layout.state(self.k, self.X, self.XD, self.H, self.HOST)

    def set_state(self, state: State) -> None:
        x, xd, held, host = self.plan.layout.columns(state)
        self.k = state.k
        self.X, self.XD, self.H, self.HOST = (self._from_columns(c) for c in (x, xd, held, host))

    def _from_columns(self, columns: list) -> list:
        if self.code.batch:
            return columns
        return [c[0].item() for c in columns]
