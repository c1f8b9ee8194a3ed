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

from array import array
from typing import Any, Callable, Sequence

import numpy as np

from . import driver
from .simulation import Simulation, signal_id
from ..model.dtypes import NUMPY_DTYPES
from ..plan.codegen import FusedCode, generate
from ..plan.plan import Plan
from ..plan.layout import State, initial_state


class FusedSimulation(driver.Driven):
    """Steps a `Plan` with fused generated code. API as `Simulation`."""

    backend = "fused"

    def __init__(self, plan: Plan, code: FusedCode | None = None) -> None:
        self.plan = plan
        self.code = code or generate(plan)
        self._width = sum(plan.signals[sid].size for _, sid in plan.record)  # cells of a row
        self._seen: tuple | None = None      # the observed signals of this step (see _observe)
        self._readers: dict[tuple, Any] = {}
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
        self._seen = None

    # -- host I/O ---------------------------------------------------------------------------------

    def set_input(self, name: str, value: Any) -> None:
        arr = self.plan.host_value(name, value)
        a, b = self.code.host_slices[name]
        self.HOST[a:b] = self._cells(arr.reshape(self.plan.n, -1))
        self._seen = None

    def _observe(self) -> tuple:
        """Every signal's cells at the current step, computed once per step (state changes
        clear it: `advance`, `set_input`, `set_state`, `restore`)."""
        seen = self._seen
        if seen is None:
            with np.errstate(all="ignore"):
                seen = self._seen = self.code.observe(self.t, self.k, self.X, self.XD, self.H, self.HOST)
        return seen

    def _reader(self, sid: int) -> Callable[[tuple], Any]:
        """Observed cells -> the value of signal `sid`: a numpy scalar or array, without the
        batch axis when N = 1 (as the interpreter gives it)."""
        s = self.plan.signals[sid]
        dtype = NUMPY_DTYPES.get(s.dtype, np.float64)
        if not self.code.batch and not s.shape:
            return lambda seen: dtype(seen[sid][0])
        if not self.code.batch:
            return lambda seen: np.array(seen[sid], dtype=dtype).reshape(s.shape)
        return lambda seen: self._array(list(seen[sid]), s.shape, dtype)

    def _read(self, key: tuple, find: Callable[[str], int]) -> Any:
        read = self._readers.get(key)
        if read is None:
            read = self._readers[key] = self._reader(find(key[1]))
        return read(self._observe())

    def output(self, name: str) -> Any:
        """Value of a top-level Outport, or of a `record` column, at the current time (without
        the batch axis when N = 1). Reads after the first in a step cost well under a microsecond."""
        return self._read(("output", name), self.plan.outport_id)

    def signal(self, name: str) -> Any:
        """Value of any signal ('block.port' or 'block') at the current time."""
        return self._read(("signal", name), self.plan.signal_id)

    def signals(self, names: Sequence[str]) -> np.ndarray:
        """Several signals ('block.port', or Outport / record names) at once, each flattened,
        side by side as floats: shape (width,) for one instance, (N, width) for a batch."""
        key = ("signals", tuple(names))
        ids = self._readers.get(key)
        if ids is None:
            ids = self._readers[key] = [signal_id(self.plan, n) for n in key[1]]
        seen = self._observe()
        if not self.code.batch:
            return np.array([c for sid in ids for c in seen[sid]], dtype=float)
        n = self.plan.n
        return np.stack([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for sid in ids for c in seen[sid]],
                        axis=1) if ids else np.zeros((n, 0))

    # -- stepping -----------------------------------------------------------------------------------


    #: Steps between checks for NaN/Inf (a fault is then located exactly by replaying the chunk).
    CHUNK = 1000

    # -- the backend protocol (driver.py) ---------------------------------------------------------

    def advance(self, stop: int, every: int, rows: list) -> None:
        k0 = self.k
        if stop <= k0:
            return
        if every <= 0:
            self._steps(stop, 0, None)
        elif self.code.batch:
            first = k0 + (-k0) % every
            table = np.empty((max(0, (stop - 1 - first) // every + 1), self._width, self.plan.n))
            try:
                self._steps(stop, every, table)
            finally:  # the rows of the steps done (all of them, or up to an interrupt)
                rows.append(table[:self._done])
        else:
            cells = array("d")
            try:
                self._steps(stop, every, cells.extend)
            finally:
                del cells[self._done * self._width:]  # a row whose step did not finish
                rows.append(cells)

    def _steps(self, stop: int, every: int, sink: Any) -> None:
        """Steps k .. stop - 1; the row of each step with k % every == 0 goes into `sink` (batch:
        the next (width, N) row of a table, scalar: a float array's ``extend``); `_done` counts
        the rows of the steps that finished."""
        step, dt, batch = self.code.step, self.plan.dt, self.code.batch
        X, XD, H, HOST, k = self.X, self.XD, self.H, self.HOST, self.k
        self._done = done = 0
        try:
            if every <= 0:
                while k < stop:
                    X = step(k * dt, k, X, XD, H, HOST, None)
                    k += 1
            else:
                while k < stop:
                    if k % every:
                        X = step(k * dt, k, X, XD, H, HOST, None)
                    else:
                        X = step(k * dt, k, X, XD, H, HOST, sink[done] if batch else sink)
                        self._done = done = done + 1
                    k += 1
        finally:
            self.X, self.k = list(X), k
            self._seen = None

    def table(self, rows: list) -> np.ndarray:
        n, width = self.plan.n, self._width
        if self.code.batch:  # (rows, width, N) tables, each cell's N values contiguous
            tables = [t for t in rows if len(t)]
            if not tables:
                return np.zeros((0, n, width))
            return (tables[0] if len(tables) == 1 else np.concatenate(tables)).transpose(0, 2, 1)
        cells = rows[0] if len(rows) == 1 else array("d", b"".join(rows))
        return np.frombuffer(cells, dtype=float).reshape(-1, 1, width) if len(cells) else np.zeros((0, n, width))

    def record_row(self) -> np.ndarray:
        row = self.code.record_now(self.t, self.k, self.X, self.XD, self.H, self.HOST)
        if self.code.batch:
            table = np.empty((self._width, self.plan.n))
            for j, cell in enumerate(row):
                table[j] = cell
            return table.T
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
        self._seen = None

    def _from_columns(self, columns: list) -> list:
        if self.code.batch:
            return columns
        return [c[0].item() for c in columns]
