"""The state of a run in one layout, computed once per plan, shared by every backend.

Everything that changes while stepping is a `State`: the step count k, the continuous state
x, each discrete state, the held outputs of sampled blocks (their value between hits) and the
host inputs. A backend keeps it however it steps fastest (the interpreter as numpy arrays,
fused code as flat lists of cells, numba as float64 arrays) and converts with `StateLayout`,
whose offsets place each discrete state, held output and host input in a flat sequence of
columns; the code generator uses the same offsets. Converting a `State` to columns and back
gives the same values and dtypes, so the run driver can hand a step from one backend to
another (`blockrun.engine.backends.driver`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..model.dtypes import NUMPY_DTYPES


@dataclass(frozen=True)
class State:
    """Everything that changes while stepping, each array with the batch axis N first."""

    k: int
    x: np.ndarray            # (N, nx) float: the continuous state
    xd: tuple                # per node index: its discrete state (N, *shape), or None
    held: dict               # signal id -> (N, *shape): outputs of sampled blocks between hits
    host: dict               # host input name -> (N, *shape), in its dtype


def _size(shape: tuple | None) -> int:
    return int(np.prod(shape)) if shape else 1


@dataclass(frozen=True)
class StateLayout:
    """Offsets of discrete states, held outputs and host inputs in their flat columns."""

    n: int
    xd_slices: dict          # node index -> (start, stop)
    held: dict               # signal id -> start (its cells are start .. start + size)
    host_slices: dict        # host input name -> (start, stop)
    n_xd: int
    n_held: int
    n_host: int
    xd_kinds: tuple          # (node index, shape, dtype) in column order
    held_kinds: tuple        # (signal id, shape, dtype name) in column order
    host_kinds: tuple        # (name, shape, dtype name) in column order
    n_nodes: int             # length of State.xd (one entry per node)

    @classmethod
    def of(cls, plan: Any) -> "StateLayout":
        xd_slices, xd_kinds, pos = {}, [], 0
        for nd in plan.discrete:
            size = _size(nd.xd_shape)
            xd_slices[nd.index] = (pos, pos + size)
            xd_kinds.append((nd.index, tuple(nd.xd_shape or ()), plan.xd0[nd.index].dtype))
            pos += size
        n_xd = pos
        held, held_kinds, pos = {}, [], 0
        for nd in plan.major:
            if nd.period > 1:
                for sid in nd.outs:
                    s = plan.signals[sid]
                    held[sid] = pos
                    held_kinds.append((sid, tuple(s.shape), s.dtype))
                    pos += s.size
        n_held = pos
        host_slices, host_kinds, pos = {}, [], 0
        for name, h in plan.inports.items():
            size = _size(h.shape)
            host_slices[name] = (pos, pos + size)
            host_kinds.append((name, tuple(h.shape), h.dtype))
            pos += size
        return cls(plan.n, xd_slices, held, host_slices, n_xd, n_held, pos, tuple(xd_kinds),
                   tuple(held_kinds), tuple(host_kinds), len(plan.xd0))

    # -- State <-> columns (each (N,), in its dtype) ----------------------------------------------

    def columns(self, state: State) -> tuple[list, list, list, list]:
        """The state's x, xd, held and host values as lists of (N,) columns in layout order."""
        n = self.n

        def cols(arr: Any, dtype: Any) -> list:
            a = np.asarray(arr, dtype=dtype).reshape(n, -1)
            return [np.array(a[:, j]) for j in range(a.shape[1])]
        x = cols(state.x, np.float64)
        xd = [c for idx, _, dt in self.xd_kinds for c in cols(state.xd[idx], dt)]
        held = [c for sid, _, dt in self.held_kinds for c in cols(state.held[sid], NUMPY_DTYPES.get(dt, np.float64))]
        host = [c for name, _, dt in self.host_kinds for c in cols(state.host[name], NUMPY_DTYPES[dt])]
        return x, xd, held, host

    def state(self, k: int, x: Sequence, xd: Sequence, held: Sequence, host: Sequence) -> State:
        """A `State` from columns as `columns` gives them (any sequence of (N,) or scalar cells)."""
        n = self.n

        def array(cells: Sequence, shape: tuple, dtype: Any) -> np.ndarray:
            if not len(cells):
                return np.zeros((n, *shape), dtype=dtype)
            a = np.stack([np.broadcast_to(np.asarray(c), (n,)) for c in cells], axis=1)
            return a.reshape((n, *shape)).astype(dtype, copy=False)
        xs = array(list(x), (len(x),), np.float64)
        xds: list = [None] * self.n_nodes
        for idx, shape, dt in self.xd_kinds:
            a, b = self.xd_slices[idx]
            xds[idx] = array(xd[a:b], shape, dt)
        held_v = {}
        for sid, shape, dt in self.held_kinds:
            a = self.held[sid]
            held_v[sid] = array(held[a:a + _size(shape)], shape, NUMPY_DTYPES.get(dt, np.float64))
        host_v = {}
        for name, shape, dt in self.host_kinds:
            a, b = self.host_slices[name]
            host_v[name] = array(host[a:b], shape, NUMPY_DTYPES[dt])
        return State(k, xs, tuple(xds), held_v, host_v)


def initial_state(plan: Any) -> State:
    """The state at t = 0: initial states, the host inputs' defaults, no held output yet
    (zeros: every sampled block runs at step 0, whose k is a multiple of every period)."""
    held = {sid: np.zeros((plan.n, *shape), dtype=NUMPY_DTYPES.get(dt, np.float64))
            for sid, shape, dt in plan.layout.held_kinds}
    return State(0, plan.x0.copy(), tuple(None if a is None else a.copy() for a in plan.xd0), held,
                 {name: h.default.copy() for name, h in plan.inports.items()})
