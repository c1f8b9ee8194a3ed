"""C99 step code of a plan: what the C backend and FMU export compile.

The generator writes the same straight-line scalar code as the fused backend
(engine/plan/codegen.py: the blocks' traced numpy methods, engine/plan/tracegen.py, and the
two hand-written emitters of Timeline and a scripted Joystick) with the state in double
arrays, as the numba backend keeps it, and translates it line by line to C
(engine/plan/cexpr.py). The C source defines, with a prefix (default ``br_``):

    void    step(double t, int64_t k, double *X, double *XD, double *H, const double *HOST,
                 const double *P, double *R)
    void    observe(double t, int64_t k, const double *X, const double *XD, const double *H,
                    const double *HOST, const double *P, double *S)
    int64_t run_chunk(int64_t k0, int64_t k1, double dt, double *X, double *XD, double *H,
                      const double *HOST, const double *P, double *rows, int64_t n_rows, int64_t every)

X is the continuous state, XD the discrete states, H the held outputs of sampled blocks,
HOST the host inputs, all in the plan's `StateLayout` order with bools as 0.0/1.0 and ints as
doubles; P the parameter values read at run time (`param_refs`: FMU export; a batch's params
that differ between instances; empty otherwise); R gets the recorded row of the step at t_k
(before the update), S every signal at t_k. `step` advances one step; `run_chunk` steps
k0 .. k1-1 and writes the row of each step with k % every == 0 into `rows` (n_rows x width;
every <= 0: none), returning the rows written. A batch (N > 1) also has

    int64_t run_batch(int64_t n, int64_t k0, int64_t k1, double dt, double *X, double *XD, double *H,
                      const double *HOST, const double *P, int64_t n_p, double *rows, int64_t n_rows,
                      int64_t every)
    void    observe_batch(int64_t n, double t, int64_t k, <the same arrays and n_p>, double *S)

run_chunk and observe of each instance i on row i of (N x size) arrays (P: N x n_p; rows:
N x n_rows x width): the instances are stepped one after another by the same scalar code.

A block with no generated code (declared `not_traced` and called through numpy by fused code)
or whose code has no C form is refused: `CUnavailable` names the blocks.
"""
from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Sequence

import numpy as np

from . import cexpr
from .liveness import step_liveness
from .codegen import _Generator, check_size, uniform
from .compiler import Node, Plan
from .tracegen import gaussian_body
from ..model.structural import Inport
from ..model.trace import Node as TNode, traced_param


class CUnavailable(RuntimeError):
    """The plan has blocks without C code (named in the message and in `blocks`)."""

    def __init__(self, message: str, blocks: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.blocks = tuple(blocks)


def typed_cell(cell: str, dtype: str) -> str:
    """A double array element read back as a cell of the signal's dtype."""
    if dtype == "bool":
        return f"({cell} != 0.0)"
    if dtype == "int":
        return f"int({cell})"
    return cell


class _CGenerator(_Generator):
    """The scalar generator with array-held state; remembers which block wrote each line."""

    def __init__(self, plan: Plan, param_refs: dict | None = None) -> None:
        super().__init__(plan, batch=False)
        self.param_refs = param_refs or {}
        self._with_refs: dict[int, Node] = {}
        self.unsupported: dict[str, str] = {}   # block path -> why
        self.owner = ""
        self.owners: list[str] = []
        self.sig_offsets: dict[int, int] = {}
        pos = 0
        for s in plan.signals:
            self.sig_offsets[s.id] = pos
            pos += s.size
        self.n_sig = pos
        #: a batch's param columns that differ between instances, read from the instance's row
        #: of P (N x len): floats and bools as doubles, integers as the 64 bits of their value
        self.p_columns: list[np.ndarray] = []
        self._p_cells: dict[bytes, str] = {}

    def constant(self, column: np.ndarray) -> str:
        """A literal where the column is one value for every instance (always when N = 1), else
        the instance's cell of P."""
        col = np.asarray(column)
        if uniform(col):
            return super().constant(col)
        key = col.tobytes() + col.dtype.str.encode()
        if key not in self._p_cells:
            kind, flat, j = col.dtype.kind, col.reshape(-1), len(self.p_columns)
            if kind in "iu":  # the integer's 64 bits, read back exactly (cexpr: _u64_bits, _i64_bits)
                self.p_columns.append(flat.astype(np.uint64 if kind == "u" else np.int64).view(np.float64))
                self._p_cells[key] = f"_{kind}64_bits(P[{j}])"
            else:
                self.p_columns.append(flat.astype(np.float64))
                self._p_cells[key] = typed_cell(f"P[{j}]", "bool" if kind == "b" else "float")
        return self._p_cells[key]

    def param_table(self) -> np.ndarray:
        """P of a batch: (N, columns) doubles, at least one column (a pointer to pass)."""
        if not self.p_columns:
            return np.zeros((self.plan.n, 1))
        return np.ascontiguousarray(np.stack(self.p_columns, axis=1))

    def emit(self, code: str) -> None:
        super().emit(code)
        self.owners.append(self.owner)

    def emit_call(self, nd: Node, what: str, x_names: Sequence[str], t: str) -> dict[str, list[str]]:
        self.owner = f"{nd.path} ({nd.type}.{what})"
        if nd.kind == "host" and what == "output" and isinstance(nd.block, Inport):
            h = self.plan.inports[nd.path]
            a, b = self.host_slices[nd.path]
            return {"out0": [typed_cell(f"HOST[{j}]", h.dtype) for j in range(a, b)]}
        derived = self.block_code(nd, what, x_names, t)
        if derived is not None:
            return derived
        why = nd.block.untraced_reason(nd.p) or "its code is a call into numpy"
        self.unsupported.setdefault(nd.path, f"{nd.type}: {why}")
        if what == "output":
            return {f"out{j}": ["_nan"] * self.plan.signals[sid].size for j, sid in enumerate(nd.outs)}
        if what == "project":
            return {"project": list(x_names)}
        return {"dx" if what == "derivative" else "xd": ["_nan"]}

    def block_code(self, nd: Node, what: str, x_names: Sequence[str], t: str) -> dict[str, list[str]] | None:
        if nd.index in self.param_refs:
            nd = self._with_refs.get(nd.index) or self._with_refs.setdefault(nd.index, self._substituted(nd))
        return super().block_code(nd, what, x_names, t)

    def _substituted(self, nd: Node) -> Node:
        """`nd` with the bound param cells of `param_refs` read from P at run time."""
        values = dict(vars(nd.p))
        for field, cells in self.param_refs[nd.index].items():
            traced = traced_param(values[field], 1)
            flat = traced.cells.reshape(-1)
            for j, ref in cells.items():
                flat[j] = TNode("ref", (), flat[j].dtype, ref)
            values[field] = traced
        return dataclasses.replace(nd, p=SimpleNamespace(**values))

    def held_read(self, sid: int, j: int) -> str:
        return typed_cell(f"H[{self.held[sid] + j}]", self.plan.signals[sid].dtype)

    def _start(self, xs: Sequence[str]) -> None:
        self.lines, self.owners, self.indent, self.owner = [], [], 1, ""
        for i, name in enumerate(xs):
            self.emit(f"{name} = X[{i}]")

    def _function(self, signature: str, fixed: dict[str, str]) -> str:
        try:
            return cexpr.function(signature, self.lines, fixed, self.owners)
        except cexpr.CTranslateError as exc:
            path = str(exc).split(" (", 1)[0]
            raise CUnavailable(f"no C code for {exc}", blocks=[path]) from None

    def sources(self, prefix: str) -> tuple[str, str]:
        """(C of step, C of observe)."""
        plan = self.plan
        xs = [f"x{i}" for i in range(plan.nx)]
        live_step, live_minor = step_liveness(plan, self.producer)
        arrays = {name: "f" for name in ("t",)}
        arrays["k"] = "i"

        self._start(xs)
        self.major_pass(xs, live_step)
        self.owner = ""
        for j, cell in enumerate(self.record_cells()):
            self.emit(f"R[{j}] = {cell}")
        new = self.emit_updates_and_stages(xs, live_minor)
        self.owner = ""
        for i, name in enumerate(new or ()):
            self.emit(f"X[{i}] = {name}")
        state = ("double *restrict X, double *restrict XD, double *restrict H, const double *restrict HOST, "
                 "const double *restrict P")
        step = self._function(f"void {prefix}step(double t, int64_t k, {state}, double *restrict R)", arrays)

        self._start(xs)
        self.major_pass(xs)
        self.owner = ""
        for s in plan.signals:
            for j, name in enumerate(self.sig_names[s.id]):
                self.emit(f"S[{self.sig_offsets[s.id] + j}] = {name}")
        # observe changes nothing: its held-output writes go to a copy (see run_chunk's H)
        observe = self._function(f"static void {prefix}observe_into(double t, int64_t k, {state}, "
                                 f"double *restrict S)", arrays)
        return step, observe


def gaussian_c() -> str:
    """``br_gaussian(s, j, e)``, the sensors' noise draw (engine/model/noise.py) in C: the lines
    of the scalar code's ``_gaussian`` translated, uint64 counters as ``uint64_t``. It uses +, -,
    *, / and sqrt of doubles only, so it gives the Python draw bit for bit."""
    lines, value = gaussian_body(False)
    return cexpr.function("static double br_gaussian(uint64_t s, uint64_t j, uint64_t e)",
                          [*lines, f"    _g = {value}"], {"s": "u", "j": "u", "e": "u"}, tail=["    return _g;"])


@dataclass(frozen=True)
class CCode:
    """The C source of a plan and the layout of its arrays."""

    source: str
    sha256: str
    prefix: str
    nx: int
    n_xd: int
    n_held: int
    n_host: int
    n_sig: int
    width: int              # recorded cells per row
    host_slices: dict
    xd_slices: dict
    held: dict              # signal id -> offset of its cells in H
    sig_offsets: dict       # signal id -> offset of its cells in observe's S
    #: a batch (N > 1): (P,), every instance's row of the params that differ; () for one instance
    columns: tuple = field(default=(), repr=False)


def generate_c(plan: Plan, prefix: str = "br_", param_refs: dict | None = None) -> CCode:
    """The C source of `plan` (N = 1); raises `CUnavailable` naming the blocks without C code,
    or `CodeTooLarge` for signals wider than the fused generator takes. `param_refs` (node
    index -> bound param field -> {flat cell index: C expression over P}) makes those param
    cells run-time values (FMU export's tunable parameters, N = 1). For a batch (N > 1) the
    same scalar code steps each instance on its own (`run_batch`, `observe_batch`), the params
    that differ between instances read from the instance's row of P (`CCode.columns`)."""
    check_size(plan)
    if plan.n != 1 and param_refs:
        raise ValueError("param_refs are for one instance (N = 1)")
    gen = _CGenerator(plan, param_refs)
    step, observe = gen.sources(prefix)
    if gen.unsupported:
        listed = "; ".join(f"{path} ({why})" for path, why in gen.unsupported.items())
        raise CUnavailable(f"no C code for the blocks of diagram {plan.name!r} that fused code calls "
                           f"through numpy: {listed}", blocks=list(gen.unsupported))
    width = len(gen.record_cells())
    lay = plan.layout
    noise = gaussian_c() + "\n" if "_gaussian" in getattr(gen, "helpers", {}) else ""
    state = "double *X, double *XD, double *H, const double *HOST, const double *P"
    source = f"""/* generated by blockrun for diagram {cexpr.comment(plan.name)[3:-3]}: one instance, C99.
   The same operations, in the same order, as the fused backend's scalar code. */
#include <math.h>
#include <stdint.h>
#include <stdbool.h>
#include <string.h>
{cexpr.PRELUDE}
#define {prefix.upper()}NX {plan.nx}
#define {prefix.upper()}NXD {lay.n_xd}
#define {prefix.upper()}NHELD {lay.n_held}
#define {prefix.upper()}NHOST {lay.n_host}
#define {prefix.upper()}NSIG {gen.n_sig}
#define {prefix.upper()}WIDTH {width}

{noise}{step}

{observe}

void {prefix}observe(double t, int64_t k, {state}, double *S) {{
    double X1[{max(plan.nx, 1)}], XD1[{max(lay.n_xd, 1)}], H1[{max(lay.n_held, 1)}];
    memcpy(X1, X, sizeof(double) * {plan.nx});
    memcpy(XD1, XD, sizeof(double) * {lay.n_xd});
    memcpy(H1, H, sizeof(double) * {lay.n_held});
    {prefix}observe_into(t, k, X1, XD1, H1, HOST, P, S);
}}

int64_t {prefix}run_chunk(int64_t k0, int64_t k1, double dt, {state}, double *rows, int64_t n_rows,
                          int64_t every) {{
    double scratch[{max(width, 1)}];
    int64_t r = 0, k;
    for (k = k0; k < k1; k++) {{
        double t = (double)k * dt;
        if (every > 0 && k % every == 0 && r < n_rows) {{
            {prefix}step(t, k, X, XD, H, HOST, P, rows + r * {width});
            r++;
        }} else {{
            {prefix}step(t, k, X, XD, H, HOST, P, scratch);
        }}
    }}
    return r;
}}
"""
    if plan.n > 1:
        source += _batch_functions(prefix)
    return CCode(source, hashlib.sha256(source.encode()).hexdigest(), prefix, plan.nx, lay.n_xd, lay.n_held,
                 lay.n_host, gen.n_sig, width, dict(gen.host_slices), dict(gen.xd_slices), dict(gen.held),
                 dict(gen.sig_offsets), (gen.param_table(),) if plan.n > 1 else ())


def _batch_functions(prefix: str) -> str:
    """run_batch and observe_batch: run_chunk and observe of each instance i, on row i of the
    (N x size) state arrays and of P (N x n_p); `rows` is (N x n_rows x width)."""
    m = prefix.upper()
    state = "double *X, double *XD, double *H, const double *HOST, const double *P, int64_t n_p"
    at = f"X + i * {m}NX, XD + i * {m}NXD, H + i * {m}NHELD, HOST + i * {m}NHOST, P + i * n_p"
    return f"""
/* a batch: each instance stepped alone by the scalar code, so it gives what it gives run on its own */
int64_t {prefix}run_batch(int64_t n, int64_t k0, int64_t k1, double dt, {state}, double *rows,
                          int64_t n_rows, int64_t every) {{
    int64_t i, r = 0;
    for (i = 0; i < n; i++)
        r = {prefix}run_chunk(k0, k1, dt, {at}, rows + i * n_rows * {m}WIDTH, n_rows, every);
    return r;
}}

void {prefix}observe_batch(int64_t n, double t, int64_t k, {state}, double *S) {{
    int64_t i;
    for (i = 0; i < n; i++)
        {prefix}observe(t, k, {at}, S + i * {m}NSIG);
}}
"""
