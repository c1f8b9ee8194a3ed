"""The source of the numba module of a plan: the fused scalar code, made compilable by numba.

`NumbaGenerator` is the scalar generator of `blockrun.engine.plan.codegen`, changed so that numba
compiles its code in nopython mode: the state lives in float64 arrays (X continuous, XD
discrete, H held outputs of sampled blocks, HOST host inputs) updated in place; the recorded
signals of a step are written into a row of a preallocated float64 table; a loop
``run_chunk(k0, k1, dt, X, XD, H, HOST, rows, every)`` steps k0..k1-1, so that a run does no
Python work per step; and the few constructs numba types differently are rewritten
(`_numba_line`). Bool signals are stored as 0.0/1.0 in those arrays. A block without
generated code (numba cannot call its numpy method) is listed in `unsupported`.

A batch (N > 1) runs the same scalar code once per instance: state arrays (N, m), one row per
instance, and ``run_batch`` steps the instances in parallel (numba's ``prange``, on the
available cores), each on its own row, so the result does not depend on the number of
threads. A parameter that differs between instances is read from the instance's row of CF
(float and bool values) or CU (integers, as uint64 bits) instead of being a literal.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..model.structural import Inport
from ..plan.codegen import _Generator, uniform
from ..plan.plan import Node, Plan
from ..plan.liveness import step_liveness

_VEC = "float64[::1]"
_MAT = "float64[:, ::1]"
_U64 = "uint64[::1]"
_STEP_SIG = f"void(float64, int64, {_VEC}, {_VEC}, {_VEC}, {_VEC}, {_VEC}{{columns}})"
_CHUNK_SIG = f"int64(int64, int64, float64, {_VEC}, {_VEC}, {_VEC}, {_VEC}, {_MAT}, int64{{columns}})"
_COLUMN_TYPES = f", {_VEC}, {_U64}"   # a batch's CF and CU rows (one instance's)
_BATCH_SIG = (f"int64(int64, int64, float64, {_MAT}, {_MAT}, {_MAT}, {_MAT}, float64[:, :, ::1], int64, "
              f"{_MAT}, uint64[:, ::1])")
_OBSERVE_BATCH_SIG = f"void(float64, int64, {_MAT}, {_MAT}, {_MAT}, {_MAT}, {_MAT}, {_MAT}, uint64[:, ::1])"


def _numba_line(code: str) -> list[str]:
    """One line of the scalar fused code, rewritten where numba's nopython mode differs:
    math.floor/math.ceil convert to an int64 in numba, which is garbage for NaN, Inf and
    |x| >= 2**63 (Python gives an exact int, or raises): use np.floor/np.ceil, the same value
    as a float."""
    return [code.replace("math.floor(", "np.floor(").replace("math.ceil(", "np.ceil(")]


#: the parallel kernels of a batch module (numba's prange over the instances)
_BATCH_KERNELS = f"""

# a batch: each instance is stepped by run_chunk on its own rows; _njit(signature, parallel=True)
# is numba.njit(signature, error_model="numpy", parallel=True)
from numba import prange


@_njit("{_BATCH_SIG}", parallel=True)
def run_batch(k0, k1, dt, X, XD, H, HOST, rows, every, CF, CU):
    \"\"\"run_chunk of every instance i (row i of each array, rows[i] its recorded rows), the
    instances spread over numba's threads: each is stepped alone, so the threads change nothing.\"\"\"
    for i in prange(X.shape[0]):
        run_chunk(k0, k1, dt, X[i], XD[i], H[i], HOST[i], rows[i], every, CF[i], CU[i])
    return X.shape[0]


@_njit("{_OBSERVE_BATCH_SIG}", parallel=True)
def observe_batch(t, k, X, XD, H, HOST, S, CF, CU):
    for i in prange(X.shape[0]):
        observe(t, k, X[i], XD[i], H[i], HOST[i], S[i], CF[i], CU[i])
"""


class NumbaGenerator(_Generator):
    """The scalar generator, writing array-indexed state and row writes instead of tuples."""

    uint64_typed = True  # uint64 literals and casts as np.uint64 (engine/plan/tracegen.py)

    def __init__(self, plan: Plan) -> None:
        super().__init__(plan, batch=False)
        self.unsupported: dict[str, str] = {}   # block path -> "Type (what, ...)"
        self._missing: dict[str, list[str]] = {}
        self.sig_offsets: dict[int, int] = {}
        pos = 0
        for s in plan.signals:
            self.sig_offsets[s.id] = pos
            pos += s.size
        self.n_sig = pos
        #: parameter columns that differ between the instances of a batch, by kind: CF (float64,
        #: bools as 0.0/1.0) and CU (uint64; int64 as its bits); the generated code reads CF[j], CU[j]
        self.cf_columns: list = []
        self.cu_columns: list = []
        self._column_names: dict[bytes, str] = {}

    def constant(self, column: np.ndarray) -> str:
        """A literal where the column is the same for every instance, else the instance's
        element of CF or CU (see the module docstring)."""
        col = np.asarray(column)
        if uniform(col):
            return super().constant(col)
        key = col.tobytes() + col.dtype.str.encode()
        name = self._column_names.get(key)
        if name is None:
            kind = col.dtype.kind
            if kind in "fb":
                name = f"CF[{len(self.cf_columns)}]"
                self.cf_columns.append(col.astype(np.float64))
                name = self._typed(name, "bool") if kind == "b" else name
            else:
                bits = col.astype(np.int64).view(np.uint64) if kind == "i" else col.astype(np.uint64)
                name = f"CU[{len(self.cu_columns)}]"
                self.cu_columns.append(bits)
                name = f"np.int64({name})" if kind == "i" else name
            self._column_names[key] = name
        return name

    def columns(self) -> tuple[np.ndarray, np.ndarray]:
        """CF (N, nf) and CU (N, nu): every instance's row of the columns the code reads."""
        n = self.plan.n
        cf = np.ascontiguousarray(np.stack(self.cf_columns, axis=1)) if self.cf_columns else np.zeros((n, 0))
        cu = (np.ascontiguousarray(np.stack(self.cu_columns, axis=1)) if self.cu_columns
              else np.zeros((n, 0), dtype=np.uint64))
        return cf, cu

    @staticmethod
    def _typed(cell: str, dtype: str) -> str:
        """A float64 array element read back in the signal's dtype (as the C code reads it)."""
        from ..plan.ccode import typed_cell  # here: importing the numba backend imports no C generator
        return typed_cell(cell, dtype)

    def emit(self, code: str) -> None:
        """Write a line, made compilable by numba (see `_numba_line`)."""
        for line in _numba_line(code):
            super().emit(line)

    def _missing_emitter(self, nd: Node, what: str) -> None:
        whats = self._missing.setdefault(nd.path, [])
        if what not in whats:
            whats.append(what)
        self.unsupported[nd.path] = f"{nd.type} ({', '.join(whats)})"

    def emit_call(self, nd: Node, what: str, x_names: Sequence[str], t: str) -> dict[str, list[str]]:
        if nd.kind == "host" and what == "output":
            h = self.plan.inports.get(nd.path)
            if isinstance(nd.block, Inport) and h is not None:
                a, b = self.host_slices[nd.path]
                return {"out0": [self._typed(f"HOST[{j}]", h.dtype) for j in range(a, b)]}
            # another host-driven block (a Joystick with source 'input'): its output traced on
            # the host's cells
            derived = self.block_code(nd, what, x_names, t)
            if derived is not None:
                return derived
            self._missing_emitter(nd, "host input")
            return self._placeholder(nd, what, x_names)
        derived = self.block_code(nd, what, x_names, t)
        if derived is not None:
            return derived
        self._missing_emitter(nd, what)
        return self._placeholder(nd, what, x_names)

    def _placeholder(self, nd: Node, what: str, x_names: Sequence[str]) -> dict[str, list[str]]:
        """Cells standing in for a block without an emitter (the code is never compiled)."""
        if what == "output":
            return {f"out{j}": ["_nan"] * self.plan.signals[sid].size for j, sid in enumerate(nd.outs)}
        if what == "project":
            return {"project": list(x_names)}
        return {"dx" if what == "derivative" else "xd": ["_nan"]}

    def held_read(self, sid: int, j: int) -> str:
        # held outputs are stored as floats: read them back with the signal's dtype
        return self._typed(f"H[{self.held[sid] + j}]", self.plan.signals[sid].dtype)

    def _header(self, xs: Sequence[str]) -> None:
        self.lines = []
        self.indent = 1
        for i, name in enumerate(xs):
            self.emit(f"{name} = X[{i}]")

    def generate_module(self) -> str:
        """Source of a module defining the compiled `step`, `observe` and `run_chunk`."""
        plan = self.plan
        nx = plan.nx
        xs = [f"x{i}" for i in range(nx)]
        live_step, live_minor = step_liveness(plan, self.producer)

        # step: outputs at t_k, the recorded row into R, discrete updates, the solver stages
        self._header(xs)
        self.major_pass(xs, live_step)
        for j, cell in enumerate(self.record_cells()):
            self.emit(f"R[{j}] = {cell}")
        new = self.emit_updates_and_stages(xs, live_minor)
        for i, name in enumerate(new or ()):
            self.emit(f"X[{i}] = {name}")
        self.emit("return")
        step = "\n".join(self.lines)

        # observe: every signal at t_k, into S
        self._header(xs)
        self.major_pass(xs)
        for s in plan.signals:
            for j, name in enumerate(self.sig_names[s.id]):
                self.emit(f"S[{self.sig_offsets[s.id] + j}] = {name}")
        self.emit("return")
        observe = "\n".join(self.lines)
        helpers = "".join(text + "\n\n" for text in getattr(self, "helpers", {}).values())
        # a batch: the parallel kernels, and each instance's parameter columns as arguments
        batch = _BATCH_KERNELS if plan.n > 1 else ""
        cols = ", CF, CU" if plan.n > 1 else ""
        types = _COLUMN_TYPES if plan.n > 1 else ""
        step_sig, chunk_sig = _STEP_SIG.format(columns=types), _CHUNK_SIG.format(columns=types)

        return f'''# generated by blockrun for diagram {plan.name!r}, numba mode (float64 state arrays)
# _njit(signature) is numba.njit(signature, error_model="numpy") given by the loader, with
# numba's disk cache pinned to this file's __pycache__ (or no disk cache): see _jit.
import math

import numpy as np

_nan = math.nan
_inf = math.inf


{helpers}@_njit("{step_sig}")
def step(t, k, X, XD, H, HOST, R{cols}):
{step}


@_njit("{step_sig}")
def observe(t, k, X, XD, H, HOST, S{cols}):
{observe}


@_njit("{chunk_sig}")
def run_chunk(k0, k1, dt, X, XD, H, HOST, rows, every{cols}):
    """Steps k0 .. k1 - 1; rows[r] gets the recorded signals of the r-th step with
    k % every == 0 (every <= 0: record nothing). Returns the number of rows written."""
    scratch = np.empty(rows.shape[1])
    r = 0
    for k in range(k0, k1):
        t = k * dt
        if every > 0 and k % every == 0 and r < rows.shape[0]:
            step(t, k, X, XD, H, HOST, rows[r]{cols})
            r += 1
        else:
            step(t, k, X, XD, H, HOST, scratch{cols})
    return r
{batch}'''
