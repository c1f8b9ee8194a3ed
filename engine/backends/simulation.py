"""Stepping a compiled `Plan`: the embedding API and the reference interpreter.

    sim = Simulation(compile(load("quad.yaml")))
    sim.set_input("throttle", 0.4)
    sim.step()                      # advance one step dt
    z = sim.output("z")             # a top-level Outport, at the current time
    rec = sim.run()                 # to the diagram's t_end, recording its 'record' signals

A step from t_k: (1) every block's outputs at t_k in topological order (sampled
blocks only at their hits; their outputs hold in between); (2) discrete updates
from those signals; (3) the solver's stages, each evaluating the continuous
blocks and the state derivatives; (4) the new states. Time is the integer step
count k, t = k * dt.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from . import driver
from ..model.dtypes import NUMPY_DTYPES
from ..plan.plan import Node, Plan
from ..base.errors import SimulationFault
from ..plan.layout import State, initial_state


@dataclass(frozen=True)
class Snapshot:
    """Everything that changes while stepping, so that `restore` repeats a run exactly."""

    k: int
    x: np.ndarray
    xd: tuple
    sig: tuple
    host: dict
    valid: bool


class Simulation(driver.Driven):
    """Steps a `Plan`. Several simulations can share one plan; each owns its state."""

    backend = "interpreted"

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self._runners: dict[int, Callable[[float, np.ndarray], None]] = {}
        self.reset()
        for node in plan.nodes:
            self._runners[node.index] = self._make_runner(node)
        self._major_runners = tuple((nd.period, self._runners[nd.index]) for nd in plan.major
                                    if nd.kind != "outport")
        self._minor_runners = tuple(self._runners[nd.index] for nd in plan.minor if nd.kind != "outport")
        self._derivs = tuple(self._make_deriv(nd) for nd in plan.stateful)
        self._updates = tuple((nd.index, nd.period, self._make_update(nd)) for nd in plan.discrete)
        self._program = plan.solver.program(plan.dt)

    # -- state ------------------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to t = 0 with the initial states and the Inports' default values."""
        self.set_state(initial_state(self.plan))

    @property
    def t(self) -> float:
        """Current simulation time in seconds (k * dt)."""
        return self.k * self.plan.dt

    def reference(self) -> "Simulation":
        """The reference interpreter: this one (the backend protocol, driver.py)."""
        return self

    def snapshot(self) -> Snapshot:
        return Snapshot(self.k, self.x.copy(), tuple(None if a is None else a.copy() for a in self.xd),
                        tuple(self.sig), {k: v.copy() for k, v in self.host.items()}, self._valid)

    def restore(self, snap: Snapshot) -> None:
        self.k = snap.k
        self.x = snap.x.copy()
        self.xd = [None if a is None else a.copy() for a in snap.xd]
        self.sig = list(snap.sig)
        self.host = {k: v.copy() for k, v in snap.host.items()}
        self._valid = snap.valid

    # -- host I/O ---------------------------------------------------------------------------------

    def set_input(self, name: str, value: Any) -> None:
        """Set a host input (a top-level Inport, or a host-driven block such as a Joystick
        with ``source: input``, by its path); the value holds until set again (broadcast over
        the batch)."""
        self.host[name] = self.plan.host_value(name, value)
        self._valid = False

    def output(self, name: str) -> Any:
        """Value of a top-level Outport, or of a `record` column, at the current time (without
        the batch axis when N = 1)."""
        return self._value(self.plan.outport_id(name))

    def signal(self, name: str) -> Any:
        """Value of any signal ('block.port' or 'block') at the current time."""
        return self._value(self.plan.signal_id(name))

    def signals(self, names: Sequence[str]) -> np.ndarray:
        """Several signals ('block.port', or Outport / record names) at once, each flattened,
        side by side as floats: shape (width,) for one instance, (N, width) for a batch."""
        self._ensure_major()
        n = self.plan.n
        cols = [self.sig[signal_id(self.plan, name)].reshape(n, -1) for name in names]
        table = np.concatenate(cols, axis=1).astype(float) if cols else np.zeros((n, 0))
        return table[0] if n == 1 else table

    def _value(self, sid: int) -> Any:
        self._ensure_major()
        v = self.sig[sid]
        return v[0].copy() if self.plan.n == 1 else v.copy()

    # -- stepping ---------------------------------------------------------------------------------

    def _make_runner(self, node: Node) -> Callable[[float, np.ndarray], None]:
        ins, outs, p, blk, xd = node.ins, node.outs, node.p, node.block, node.index
        a, b = node.x_start, node.x_stop
        host_name = node.path if node.kind == "host" else None
        state = node.x_shape is not None
        scalar_state = node.x_shape == ()
        output = blk.output
        single = len(outs) == 1

        def run(t: float, x: np.ndarray) -> None:
            s = self.sig
            xs = (x[:, a] if scalar_state else x[:, a:b]) if state else None
            u = (self.host[host_name],) if host_name is not None else tuple(s[i] for i in ins)
            res = output(t, u, xs, self.xd[xd], p)
            if single:
                s[outs[0]] = res
            else:
                for i, r in zip(outs, res):
                    s[i] = r
        return run

    def _make_deriv(self, node: Node) -> Callable[[float, np.ndarray, np.ndarray], None]:
        ins, p, deriv, idx = node.ins, node.p, node.block.derivative, node.index
        a, b = node.x_start, node.x_stop
        scalar = node.x_shape == ()

        def run(t: float, x: np.ndarray, dx: np.ndarray) -> None:
            s = self.sig
            if scalar:
                dx[:, a] = deriv(t, tuple(s[i] for i in ins), x[:, a], self.xd[idx], p)
            else:
                dx[:, a:b] = deriv(t, tuple(s[i] for i in ins), x[:, a:b], self.xd[idx], p)
        return run

    def _make_update(self, node: Node) -> Callable[[float], np.ndarray]:
        ins, p, update, idx = node.ins, node.p, node.block.update, node.index
        a, b = node.x_start, node.x_stop
        state = node.x_shape is not None
        scalar = node.x_shape == ()

        def run(t: float) -> np.ndarray:
            s = self.sig
            xs = (self.x[:, a] if scalar else self.x[:, a:b]) if state else None
            return update(t, tuple(s[i] for i in ins), xs, self.xd[idx], p)
        return run

    def _ensure_major(self) -> None:
        if self._valid:
            return
        k, t, x = self.k, self.k * self.plan.dt, self.x
        with np.errstate(all="ignore"):
            for period, run in self._major_runners:
                if period <= 1 or k % period == 0:
                    run(t, x)
        self._valid = True

    def _derivatives(self, t: float, x: np.ndarray) -> np.ndarray:
        dx = np.empty_like(x)
        for d in self._derivs:
            d(t, x, dx)
        return dx

    def _advance(self) -> None:
        plan = self.plan
        self._ensure_major()
        k, h = self.k, plan.dt
        t = k * h
        with np.errstate(all="ignore"):
            pending = [(idx, upd(t)) for idx, period, upd in self._updates if period <= 1 or k % period == 0]
            if plan.nx:
                x = self.x
                ks = [self._derivatives(t, x)]
                for stage in self._program.stages:  # solvers.py: the stages, written once
                    xs = x.copy()
                    for j, w in stage.terms:
                        xs += w * ks[j]
                    ts = t + stage.offset
                    for run in self._minor_runners:
                        run(ts, xs)
                    ks.append(self._derivatives(ts, xs))
                x_new = x.copy()
                for j, w in self._program.end:
                    x_new += w * ks[j]
                for nd in plan.projecting:
                    a, b = nd.x_start, nd.x_stop
                    view = x_new[:, a] if nd.x_shape == () else x_new[:, a:b]
                    view[...] = nd.block.project(view, nd.p)
                self.x = x_new
        for idx, value in pending:
            self.xd[idx] = value
        self.k = k + 1
        self._valid = False

    # -- the backend protocol (driver.py) ---------------------------------------------------------

    #: Steps between checks, progress calls and stop polls in `run`.
    CHUNK = 200

    def advance(self, stop: int, every: int, rows: list) -> None:
        while self.k < stop:
            if every > 0 and self.k % every == 0:
                rows.append(self.record_row())
            self._advance()

    def table(self, rows: list) -> np.ndarray:
        return np.stack(rows) if rows else np.zeros((0, self.plan.n, self._width()))

    def _width(self) -> int:
        return sum(self.plan.signals[sid].size for _, sid in self.plan.record)

    def record_row(self) -> np.ndarray:
        self._ensure_major()
        n = self.plan.n
        row = [np.asarray(self.sig[sid], dtype=float).reshape(n, -1) for _, sid in self.plan.record]
        return np.concatenate(row, axis=1) if row else np.zeros((n, 0))

    def state_finite(self) -> bool:
        return bool(np.isfinite(self.x).all())

    def get_state(self) -> State:
        held = {}
        for nd in self.plan.major:
            if nd.period > 1:
                for sid in nd.outs:
                    s = self.plan.signals[sid]
                    v = self.sig[sid]
                    held[sid] = (np.zeros((self.plan.n, *s.shape), dtype=NUMPY_DTYPES.get(s.dtype, np.float64))
                                 if v is None else v)
        return State(self.k, self.x, tuple(self.xd), held, dict(self.host))

    def set_state(self, state: State) -> None:
        self.k = state.k
        self.x = np.array(state.x, dtype=np.float64)
        self.xd = [None if a is None else np.array(a) for a in state.xd]
        self.sig = [None] * len(self.plan.signals)
        for sid, v in state.held.items():
            self.sig[sid] = np.array(v)
        self.host = {name: np.array(v) for name, v in state.host.items()}
        self._valid = False

    def fault(self) -> SimulationFault | None:
        """The fault at the current step: the first block/port (in evaluation order) whose output
        is NaN or Inf, else the first block whose state is; None if there is none."""
        self._ensure_major()
        plan = self.plan
        for nd in plan.major:
            for sid, port in zip(nd.outs, nd.out_ports):
                v = self.sig[sid]
                if v is not None and v.dtype.kind == "f" and not np.isfinite(v).all():
                    what = "NaN" if np.isnan(v).any() else "infinite"
                    return SimulationFault(f"output of {nd.type} block is {what}", block=nd.path, port=port,
                                           t=self.t, step=self.k)
        for nd in plan.stateful:
            a, b = nd.x_start, nd.x_stop
            if not np.isfinite(self.x[:, a:b]).all():
                return SimulationFault(f"state of {nd.type} block became NaN or infinite", block=nd.path,
                                       port="state", t=self.t, step=self.k,
                                       hint="the step dt may be too large for this system (instability)")
        return None

    # -- runs ---------------------------------------------------------------------------------------

def signal_id(plan: Plan, name: str) -> int:
    """The signal `name` names: a top-level Outport or `record` column, else 'block.port'."""
    if name in plan.outports or any(column == name for column, _ in plan.record):
        return plan.outport_id(name)
    try:
        return plan.signal_id(name)
    except KeyError:
        raise KeyError(f"no Outport, record column or signal named {name!r}") from None
