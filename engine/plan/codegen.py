"""Fused execution: one generated straight-line Python function per diagram.

`generate(plan, batch)` turns an execution plan into the source of three functions:

    step(t, k, X, XD, H, HOST, R) -> X_next       one whole step from t_k: outputs, the recorded
                                                   row into R (when not None, see `emit_record`),
                                                   discrete updates, every solver stage, the new state
    record_now(t, k, X, XD, H, HOST) -> rec        the recorded signals at t_k
    observe(t, k, X, XD, H, HOST) -> signals       every signal at t_k (for output/signal/faults)

Every signal *element* is a local variable (a vector of 3 is three locals), every
uniform parameter a literal, and there is no per-block dispatch. X (continuous state),
XD (discrete state), H (held outputs of sampled blocks) and HOST (host inputs) are flat
lists of *cells*: Python floats when the plan has one instance ("scalar" code, using the
math module), numpy arrays of shape (N,) for a batch ("batch" code, using numpy).

A block's code is derived from its numpy methods, run on traced values (engine/model/trace.py,
engine/plan/tracegen.py). A block that cannot be traced says why (`Block.not_traced`,
`Block.untraced_reason`) and either writes its output code by hand through an `Emitter`
(``emit_output(e, p)``, engine/plan/emitter.py) or is called: the generated code calls its
numpy method on arrays built from the cells (engine/plan/numpycalls.py). Which blocks a pass
computes at all is engine/plan/liveness.py's.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..base.errors import printable
from .plan import Node, Plan
from .batchcse import Reuse
from .emitter import Emitter
from .liveness import held_signals, live, producers, step_liveness
from .numpycalls import NumpyCalls
from .sizecheck import MAX_FUSED_ELEMENTS, CodeTooLarge, check_size  # noqa: F401  (part of this module's face)
from .tracegen import derive, untraced
from .tracegen import literal as _lit  # a Python literal that round-trips the value exactly


def _comment(text: str) -> str:
    """A one-line comment of generated code. Names are identifiers by the loader's rule
    (names.py); escaping what is not printable keeps a line break out of the code anyway."""
    return "# " + printable(text)



def uniform(column: np.ndarray) -> bool:
    """True if a bound param column has one value for every instance of the batch (a NaN
    never counts as one value: it is written where it is read)."""
    first = column.reshape(-1)[0] if column.size else 0.0
    return column.size <= 1 or bool(np.all(column == first)) and not (column.dtype.kind == "f" and np.isnan(first))

class _Generator(NumpyCalls):
    """Writes the step functions of one plan in one mode (scalar or batch); the numba backend
    subclasses it (engine/backends/numbagen.py)."""

    def __init__(self, plan: Plan, batch: bool) -> None:
        self.plan = plan
        self.batch = batch
        self.lines: list[str] = []
        self.indent = 1
        self.counter = 0
        self.reuse: Reuse | None = None   # batch code: one per generated function (see `generate`)
        self.globals: dict[str, Any] = {"np": np, "math": math, "_nan": math.nan, "_inf": math.inf}
        self.consts: dict[bytes, str] = {}
        # cells of every signal: local names s{sid}_{i}
        self.sig_names = {s.id: [f"s{s.id}_{i}" for i in range(s.size)] for s in plan.signals}
        self.sig_cells = dict(self.sig_names)
        # discrete states, held outputs and host inputs: offsets into flat lists (the plan's layout)
        lay = plan.layout
        self.xd_slices: dict[int, tuple[int, int]] = dict(lay.xd_slices)
        self.held: dict[int, int] = dict(lay.held)
        self.host_slices: dict[str, tuple[int, int]] = dict(lay.host_slices)
        self.n_xd, self.n_held, self.n_host = lay.n_xd, lay.n_held, lay.n_host
        self.producer = producers(plan)

    # -- bookkeeping ---------------------------------------------------------------------------

    def fresh(self) -> str:
        self.counter += 1
        return f"_v{self.counter}"

    def emit(self, code: str) -> None:
        line = "    " * self.indent + code
        if self.reuse is not None:  # batch code: values computed once (engine/plan/batchcse.py)
            line = self.reuse.line(line, nested=self.indent > 1)
        self.lines.append(line)

    def constant(self, column: np.ndarray) -> str:
        col = np.asarray(column)
        if uniform(col):
            first = col.reshape(-1)[0] if col.size else 0.0
            if col.dtype.kind == "b":
                return "True" if bool(first) else "False"
            return _lit(first)
        key = col.tobytes() + col.dtype.str.encode()
        if key not in self.consts:
            name = f"_c{len(self.consts)}"
            self.consts[key] = name
            self.globals[name] = np.array(col, dtype=col.dtype)
        return self.consts[key]

    def bind_global(self, prefix: str, value: Any) -> str:
        name = f"_{prefix}{len(self.globals)}"
        self.globals[name] = value
        return name

    # -- one block ---------------------------------------------------------------------------

    def block_code(self, nd: Node, what: str, x_names: Sequence[str], t: str) -> dict[str, list[str]] | None:
        """The result cells of `nd`'s `what`, from its hand-written ``emit_output`` if it has
        one (engine/plan/emitter.py), else traced from its numpy method (engine/plan/tracegen.py);
        None for a block that declares it cannot be traced (`Block.untraced_reason`): its numpy
        method is called."""
        method = getattr(nd.block, "emit_output", None) if what == "output" else None
        if method is not None and nd.kind != "host":
            e = Emitter(self, t)
            if method(e, nd.p) is not NotImplemented:
                return e.results
        if untraced(self, nd):
            return None
        return derive(self, nd, what, x_names, t)

    def emit_call(self, nd: Node, what: str, x_names: Sequence[str], t: str) -> dict[str, list[str]]:
        """Emit one of output/derivative/update/project for `nd`; return the result cells."""
        derived = self.block_code(nd, what, x_names, t)
        if derived is not None:
            return derived
        return self.call_numpy(nd, what, x_names, t)

    def emit_outputs(self, nd: Node, x_names: Sequence[str], t: str) -> None:
        res = self.emit_call(nd, "output", x_names, t)
        for j, sid in enumerate(nd.outs):
            cells = res.get(f"out{j}")
            if cells is None:
                raise ValueError(f"{nd.type}.emit_output gave no cells for output {j}")
            names = self.sig_names[sid]
            if len(cells) == 1 and len(names) > 1:
                cells = cells * len(names)
            if len(cells) != len(names):
                raise ValueError(f"{nd.type}.emit_output gave {len(cells)} cells for a signal of {len(names)}")
            for name, cell in zip(names, cells):
                if name != cell:
                    self.emit(f"{name} = {cell}")

    # -- passes --------------------------------------------------------------------------------

    def x_cells(self, nd: Node, xs: Sequence[str]) -> list[str]:
        return list(xs[nd.x_start:nd.x_stop]) if nd.x_shape is not None else []

    def major_pass(self, xs: Sequence[str], live: set[int] | None = None) -> None:
        for nd in self.plan.major:
            if nd.kind == "outport" or (live is not None and nd.index not in live):
                continue
            if nd.period <= 1:
                self.emit(_comment(f"{nd.path} ({nd.type})"))
                self.emit_outputs(nd, self.x_cells(nd, xs), "t")
                continue
            self.emit(_comment(f"{nd.path} ({nd.type}), sampled every {nd.period} steps"))
            self.emit(f"if k % {nd.period} == 0:")
            self.indent += 1
            self.emit_outputs(nd, self.x_cells(nd, xs), "t")
            for sid in nd.outs:
                for j, name in enumerate(self.sig_names[sid]):
                    self.emit(f"H[{self.held[sid] + j}] = {name}")
            self.indent -= 1
            self.emit("else:")
            self.indent += 1
            for sid in nd.outs:
                for j, name in enumerate(self.sig_names[sid]):
                    self.emit(f"{name} = {self.held_read(sid, j)}")
            self.indent -= 1

    def held_read(self, sid: int, j: int) -> str:
        """The expression that reads element j of a sampled block's held output (a hook:
        the numba generator stores every cell as a float and converts back)."""
        return f"H[{self.held[sid] + j}]"

    def minor_pass(self, xs: Sequence[str], t: str, live: set[int] | None = None) -> None:
        for nd in self.plan.minor:
            if nd.kind == "outport" or (live is not None and nd.index not in live):
                continue
            self.emit(_comment(f"{nd.path} ({nd.type})"))
            self.emit_outputs(nd, self.x_cells(nd, xs), t)

    def derivatives(self, xs: Sequence[str], t: str, stage: int) -> list[str]:
        d = [f"d{stage}_{i}" for i in range(self.plan.nx)]
        for nd in self.plan.stateful:
            res = self.emit_call(nd, "derivative", self.x_cells(nd, xs), t)
            cells = res["dx"]
            size = nd.x_stop - nd.x_start
            if len(cells) == 1 and size > 1:
                cells = cells * size
            for name, cell in zip(d[nd.x_start:nd.x_stop], cells):
                self.emit(f"{name} = {cell}")
        return d

    def record_cells(self) -> list[str]:
        cells: list[str] = []
        for _, sid in self.plan.record:
            cells += self.sig_names[sid]
        return cells

    def emit_record(self, cells: Sequence[str]) -> None:
        """The recorded row of the step, given only when asked for (``R`` is not None): batch
        code writes each cell into row j of R, a (width, N) view of the run's preallocated table
        (no tuple of arrays kept per step, no copy later); scalar code hands R, the ``extend`` of
        a float array, the row as one tuple."""
        if not cells:
            return
        self.emit("if R is not None:")
        self.indent += 1
        if self.batch:
            for j, cell in enumerate(cells):
                self.emit(f"R[{j}] = {cell}")
        else:
            self.emit(f"R(({', '.join(cells)},))")
        self.indent -= 1

    def emit_updates_and_stages(self, xs: Sequence[str], live_minor: set) -> list[str] | None:
        """The rest of a step after the pass at t_k: each discrete state's update from the
        signals at t_k, the solver's stages (minor passes) and the projection; the new discrete
        states are written to XD last, after every stage has read the old ones. Returns the
        names of the new continuous state (None without continuous state)."""
        plan = self.plan
        nx = plan.nx
        pending = []
        for nd in plan.discrete:
            a, b = self.xd_slices[nd.index]
            if nd.period > 1:
                self.emit(f"if k % {nd.period} == 0:")
                self.indent += 1
            cells = self.emit_call(nd, "update", self.x_cells(nd, xs), "t")["xd"]
            if len(cells) == 1 and b - a > 1:
                cells = cells * (b - a)
            names = [f"nxd{j}" for j in range(a, b)]
            for name, cell in zip(names, cells):
                self.emit(f"{name} = {cell}")
            if nd.period > 1:
                self.indent -= 1
                self.emit("else:")
                self.indent += 1
                for j, name in zip(range(a, b), names):
                    self.emit(f"{name} = XD[{j}]")
                self.indent -= 1
            pending += list(zip(range(a, b), names))
        new = None
        if nx:
            program = plan.solver.program(plan.dt)  # solvers.py: the stages, written once
            ks = [self.derivatives(xs, "t", 0)]
            for s, stage in enumerate(program.stages, start=1):
                for i in range(nx):
                    terms = "".join(f" + {_lit(w)} * {ks[j][i]}" for j, w in stage.terms)
                    self.emit(f"y{i} = x{i}{terms}")
                ts = f"_t{s}"
                self.emit(f"{ts} = t + {_lit(stage.offset)}")
                ys = [f"y{i}" for i in range(nx)]
                self.minor_pass(ys, ts, live_minor)
                ks.append(self.derivatives(ys, ts, s))
            new = [f"n{i}" for i in range(nx)]
            for i in range(nx):
                terms = "".join(f" + {_lit(w)} * {ks[j][i]}" for j, w in program.end)
                self.emit(f"n{i} = x{i}{terms}")
            for nd in plan.projecting:
                res = self.emit_call(nd, "project", new[nd.x_start:nd.x_stop], "t")
                for name, cell in zip(new[nd.x_start:nd.x_stop], res["project"]):
                    if name != cell:
                        self.emit(f"{name} = {cell}")
        for j, name in pending:
            self.emit(f"XD[{j}] = {name}")
        return new

    def generate(self) -> str:
        plan = self.plan
        nx = plan.nx
        xs = [f"x{i}" for i in range(nx)]
        head = "t, k, X, XD, H, HOST"
        out: list[str] = []

        def header(name: str) -> None:
            self.lines = []
            self.indent = 1
            self.reuse = Reuse() if self.batch else None
            self.emit(f"{', '.join(xs)}{',' if nx else ''} = X" if nx else "pass")

        record_sids = {sid for _, sid in plan.record}
        live_step, live_minor = step_liveness(plan, self.producer)
        # step
        header("step")
        self.major_pass(xs, live_step)
        rec = self.record_cells()
        self.emit_record(rec)
        new = self.emit_updates_and_stages(xs, live_minor)
        xnext = f"({', '.join(new)},)" if new else "X"
        self.emit(f"return {xnext}")
        out.append(f"def step({head}, R):\n" + "\n".join(self.lines))

        # record_now
        header("record_now")
        self.major_pass(xs, live(plan, self.producer, record_sids | held_signals(plan)))
        self.emit(f"return ({', '.join(rec)}{',' if rec else ''})")
        out.append(f"def record_now({head}):\n" + "\n".join(self.lines))

        # observe
        header("observe")
        self.major_pass(xs)
        every = []
        for s in plan.signals:
            every.append(f"({', '.join(self.sig_names[s.id])},)")
        self.emit(f"return ({', '.join(every)}{',' if every else ''})")
        out.append(f"def observe({head}):\n" + "\n".join(self.lines))
        mode = "batch (numpy arrays of N cells)" if self.batch else "scalar (Python floats)"
        return f"# generated by blockrun for diagram {plan.name!r}, {mode} mode\n\n" + "\n\n\n".join(out) + "\n"


@dataclass(frozen=True)
class FusedCode:
    """Generated source and its compiled functions."""

    source: str
    step: Callable
    record_now: Callable
    observe: Callable
    batch: bool
    n_xd: int
    n_held: int
    host_slices: dict
    xd_slices: dict
    held: dict          # signal id -> offset of its cells in H (sampled blocks)
    sha256: str


def generate(plan: Plan, batch: bool | None = None) -> FusedCode:
    """Generate and compile the fused step code of `plan` (batch mode when N > 1); a plan with
    more than `MAX_FUSED_ELEMENTS` signal elements raises `CodeTooLarge` before any work."""
    check_size(plan)
    batch = plan.n > 1 if batch is None else batch
    gen = _Generator(plan, batch)
    source = gen.generate()
    namespace = dict(gen.globals)
    code = compile(source, f"<blockrun fused {plan.name}>", "exec")
    exec(code, namespace)  # our own generated source, from checked blocks and numeric literals
    return FusedCode(source, namespace["step"], namespace["record_now"], namespace["observe"], batch,
                     gen.n_xd, gen.n_held, gen.host_slices, gen.xd_slices, dict(gen.held),
                     hashlib.sha256(source.encode()).hexdigest())
