"""`FusedSimulation`: the `Simulation` API on generated straight-line step code.

Same behaviour as the reference interpreter (`blockrun.engine.simulation`), much less
overhead per step. State is kept as flat lists of cells (floats for one instance, (N,)
arrays for a batch) and converted to arrays only when asked for. When a step raises a
math error (scalar code uses the math module, which raises where numpy returns NaN/Inf)
or produces a non-finite value, that step is repeated by the interpreter, which reports
the fault exactly as it would have, naming the first block and port.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .codegen import FusedCode, generate
from .compiler import Plan
from .errors import SimulationFault
from .recording import Recording
from .simulation import Simulation, Snapshot


class FusedSimulation:
    """Steps a `Plan` with fused generated code. API as `Simulation`."""

    backend = "fused"

    def __init__(self, plan: Plan, code: FusedCode | None = None) -> None:
        self.plan = plan
        self.code = code or generate(plan)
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
        p = self.plan
        self.k = 0
        self.X = self._cells(p.x0)
        xd: list = [0.0] * self.code.n_xd if not self.code.batch else [np.zeros(p.n)] * self.code.n_xd
        for idx, (a, b) in self.code.xd_slices.items():
            init = p.xd0[idx]
            xd[a:b] = self._cells(init.reshape(p.n, -1))
        self.XD = xd
        self.H: list = [0.0] * self.code.n_held if not self.code.batch else [np.zeros(p.n)] * self.code.n_held
        host: list = []
        for name, h in p.inports.items():
            host += self._cells(h.default.reshape(p.n, -1))
        self.HOST = host

    @property
    def t(self) -> float:
        return self.k * self.plan.dt

    @property
    def x(self) -> np.ndarray:
        return self._array(list(self.X), (self.plan.nx,))

    def snapshot(self) -> tuple:
        return (self.k, tuple(self.X), tuple(self.XD), tuple(self.H), tuple(self.HOST))

    def restore(self, snap: tuple) -> None:
        self.k, X, XD, H, HOST = snap
        self.X, self.XD, self.H, self.HOST = list(X), list(XD), list(H), list(HOST)

    # -- host I/O ---------------------------------------------------------------------------------

    def set_input(self, name: str, value: Any) -> None:
        if name not in self.plan.inports:
            raise KeyError(f"no host input named {name!r}; inputs: {', '.join(self.plan.inports) or 'none'}")
        h = self.plan.inports[name]
        dtype = {"float": np.float64, "bool": np.bool_, "int": np.int64}[h.dtype]
        try:
            arr = np.broadcast_to(np.asarray(value, dtype=dtype), (self.plan.n, *h.shape))
        except ValueError:
            raise ValueError(f"input {name!r} takes shape {h.shape} (per instance), got {np.shape(value)}") from None
        a, b = self.code.host_slices[name]
        self.HOST[a:b] = self._cells(np.array(arr).reshape(self.plan.n, -1))

    def _observe(self) -> tuple:
        with np.errstate(all="ignore"):
            return self.code.observe(self.t, self.k, self.X, self.XD, self.H, self.HOST)

    def _value(self, sid: int) -> Any:
        s = self.plan.signals[sid]
        cells = list(self._observe()[sid])
        dtype = {"float": np.float64, "bool": np.bool_, "int": np.int64}.get(s.dtype, np.float64)
        v = self._array(cells, s.shape, dtype)
        return v[0].copy() if self.plan.n == 1 else v

    def output(self, name: str) -> Any:
        if name not in self.plan.outports:
            raise KeyError(f"no top-level Outport named {name!r}; outports: "
                           f"{', '.join(self.plan.outports) or 'none'}")
        return self._value(self.plan.outports[name])

    def signal(self, name: str) -> Any:
        return self._value(self.plan.signal_id(name))

    # -- stepping -----------------------------------------------------------------------------------

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self._one_step(None)

    def _one_step(self, rec: Recording | None) -> tuple | None:
        """One step; returns the recorded row at t_k (before the step)."""
        t = self.k * self.plan.dt
        try:
            with np.errstate(all="ignore"):
                X, row = self.code.step(t, self.k, self.X, self.XD, self.H, self.HOST)
        except (ArithmeticError, ValueError):
            # math raises where numpy gives NaN/Inf: let the interpreter do this step and report
            self._interpreted_step(rec)
            return None
        self.X = list(X)
        self.k += 1
        return row

    def _reference(self) -> Simulation:
        """An interpreter positioned exactly where this simulation is."""
        ref = Simulation(self.plan)
        plan = self.plan
        ref.k = self.k
        ref.x = self._array(list(self.X), (plan.nx,))
        for idx, (a, b) in self.code.xd_slices.items():
            ref.xd[idx] = self._array(list(self.XD[a:b]), plan.xd0[idx].shape[1:])
        for name, h in plan.inports.items():
            a, b = self.code.host_slices[name]
            dtype = {"float": np.float64, "bool": np.bool_, "int": np.int64}[h.dtype]
            ref.host[name] = self._array(list(self.HOST[a:b]), h.shape, dtype)
        try:
            cells = self._observe()
        except (ArithmeticError, ValueError):
            cells = None
        if cells is not None:
            for s in plan.signals:
                dtype = {"float": np.float64, "bool": np.bool_, "int": np.int64}.get(s.dtype, np.float64)
                ref.sig[s.id] = self._array(list(cells[s.id]), s.shape, dtype)
            ref._valid = True
        else:  # held outputs come from H; recompute the rest
            ref._valid = False
        return ref

    def _interpreted_step(self, rec: Recording | None) -> None:
        ref = self._reference()
        if rec is not None:
            ref._check_and_record(Recording(self.plan))  # raises if the fault is already at t_k
        ref._advance()
        ref._ensure_major()
        ref._check_and_record(Recording(self.plan))  # raises SimulationFault naming the block
        raise SimulationFault("a math error in the fused code that the interpreter did not reproduce",
                              t=self.t, step=self.k,
                              hint="run with --backend interpreted and report this as a bug")

    def check_finite(self) -> None:
        if not np.isfinite(self.x).all():
            self._reference().check_finite()

    def run(self, t_end: float | None = None, *, record_every: int = 1,
            recording: Recording | None = None,
            progress: Callable[[int, int], None] | None = None) -> Recording:
        plan = self.plan
        end = plan.n_steps if t_end is None else int(np.floor(t_end / plan.dt + 1e-9))
        rec = recording if recording is not None else Recording(plan)
        every = max(1, int(record_every))
        shapes = [plan.signals[sid] for _, sid in plan.record]
        offsets = []
        pos = 0
        for s in shapes:
            offsets.append((pos, pos + s.size, s.shape))
            pos += s.size
        n = plan.n
        batch = self.code.batch

        def append(t: float, row: tuple) -> None:
            if batch:
                vals = [np.stack([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for c in row[a:b]], axis=1)
                        .reshape((n, *shape)) for a, b, shape in offsets]
            else:
                vals = [np.array(row[a:b], dtype=float).reshape((1, *shape)) for a, b, shape in offsets]
            rec.append(t, vals)

        def finite(values: Any) -> bool:
            if batch:
                return all(np.isfinite(np.asarray(v, dtype=float)).all() for v in values)
            total = float(sum(values)) if values else 0.0
            return total - total == 0.0 or all(np.isfinite(np.asarray(values, dtype=float)))

        step, dt = self.code.step, plan.dt
        X, XD, H, HOST = self.X, self.XD, self.H, self.HOST
        k = self.k
        if k >= end:
            self._record_now(append)
            return rec
        with np.errstate(all="ignore"):
            k, X = self._loop(k, end, X, XD, H, HOST, step, dt, every, append, finite, rec, progress)
        self.X, self.k = list(X), k
        self._record_now(append)
        return rec

    def _loop(self, k, end, X, XD, H, HOST, step, dt, every, append, finite, rec, progress):
        while k < end:
            t = k * dt
            try:
                Xn, row = step(t, k, X, XD, H, HOST)
            except (ArithmeticError, ValueError):
                self.X, self.k = list(X), k
                self._interpreted_step(rec)
                raise  # unreachable: _interpreted_step always raises
            if not (finite(row) and finite(Xn)):
                self.X, self.k = list(X), k
                self._interpreted_step(rec)
            if k % every == 0:
                append(t, row)
            X = Xn
            k += 1
            if progress is not None:
                progress(k, end)
        return k, X

    def _record_now(self, append: Callable) -> None:
        with np.errstate(all="ignore"):
            row = self.code.record_now(self.t, self.k, self.X, self.XD, self.H, self.HOST)
        append(self.t, row)
