"""Fused execution: one generated straight-line Python function per diagram.

`generate(plan, batch)` turns an execution plan into the source of three functions:

    step(t, k, X, XD, H, HOST) -> (X_next, rec)   one whole step from t_k: outputs, discrete
                                                   updates, every solver stage, the new state
    record_now(t, k, X, XD, H, HOST) -> rec        the recorded signals at t_k
    observe(t, k, X, XD, H, HOST) -> signals       every signal at t_k (for output/signal/faults)

Every signal *element* is a local variable (a vector of 3 is three locals), every
uniform parameter a literal, and there is no per-block dispatch. X (continuous state),
XD (discrete state), H (held outputs of sampled blocks) and HOST (host inputs) are flat
lists of *cells*: Python floats when the plan has one instance ("scalar" code, using the
math module), numpy arrays of shape (N,) for a batch ("batch" code, using numpy).

A block's code is derived from its numpy methods, run on traced values (engine/model/trace.py,
engine/plan/tracegen.py). A block that cannot be traced says why (`Block.not_traced`,
`Block.untraced_reason`) and either writes its code by hand through an `Emitter`
(``emit_output(e, p)``, ...) or is called: the generated code calls its numpy method on
arrays built from the cells.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .compiler import Node, Plan
from ..base.errors import printable
from .tracegen import derive, untraced
from .tracegen import literal as _lit  # a Python literal that round-trips the value exactly

def _comment(text: str) -> str:
    """A one-line comment of generated code. Names are identifiers by the loader's rule
    (names.py); escaping what is not printable keeps a line break out of the code anyway."""
    return "# " + printable(text)


class Emitter:
    """What a hand-written ``emit_*`` method writes through: cells in, code lines out. Only for
    the few blocks whose numpy methods cannot be traced (`Block.not_traced`, e.g. a table
    search); every other block's code is derived from its numpy methods (engine/plan/tracegen.py).

    Cells are Python expressions (strings). `u(i)` gives the cells of input i, `x()` and
    `xd()` those of the block's state, `c(array)` the cells of a bound parameter array of
    shape (N, ...), `let(expr)` a local. Results are given with `out(j, cells)`, `dx(cells)`,
    `next_xd(cells)` and `project(cells)`; a list of one cell is broadcast to the port's size.
    """

    def __init__(self, gen: "_Generator", node: Node, x_names: Sequence[str], t: str,
                 section: str = "output") -> None:
        self._g = gen
        self.node = node
        self.section = section
        self.batch = gen.batch
        self.t = t
        self._x = list(x_names)
        self.results: dict[str, list[str]] = {}

    # -- reading -----------------------------------------------------------------------------

    def u(self, i: int) -> list[str]:
        if self.section == "output" and not self.node.block.input_ports()[i].feedthrough:
            raise ValueError(f"{self.node.type}.emit_output reads input {i}, which it declares "
                             "without direct feedthrough")
        return list(self._g.sig_cells[self.node.ins[i]])

    def x(self) -> list[str]:
        return list(self._x)

    def xd(self) -> list[str]:
        a, b = self._g.xd_slices[self.node.index]
        return [f"XD[{j}]" for j in range(a, b)]

    def c(self, arr: Any) -> list[str]:
        """Cells of a bound param array (N, *shape): literals where uniform over the batch."""
        a = np.asarray(arr)
        n = a.shape[0] if a.ndim else 1
        cols = a.reshape(n, -1) if a.ndim else a.reshape(1, 1)
        return [self._g.constant(cols[:, j]) for j in range(cols.shape[1])]

    def c1(self, arr: Any) -> str:
        cells = self.c(arr)
        if len(cells) != 1:
            raise ValueError(f"expected a scalar parameter, got {len(cells)} elements")
        return cells[0]

    def tmp(self) -> str:
        return self._g.fresh()

    def line(self, code: str) -> None:
        self._g.emit(code)

    def let(self, expr: str) -> str:
        """Assign `expr` to a fresh local and return its name (to use it several times)."""
        name = self.tmp()
        self.line(f"{name} = {expr}")
        return name

    # -- writing -----------------------------------------------------------------------------

    def out(self, j: int, cells: Sequence[str]) -> None:
        self.results[f"out{j}"] = list(cells)

    def dx(self, cells: Sequence[str]) -> None:
        self.results["dx"] = list(cells)

    def next_xd(self, cells: Sequence[str]) -> None:
        self.results["xd"] = list(cells)

    def project(self, cells: Sequence[str]) -> None:
        self.results["project"] = list(cells)


def _size(shape: tuple | None) -> int:
    return int(np.prod(shape)) if shape else 1


class _Generator:
    def __init__(self, plan: Plan, batch: bool) -> None:
        self.plan = plan
        self.batch = batch
        self.lines: list[str] = []
        self.indent = 1
        self.counter = 0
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
        self.producer = {sid: nd for nd in plan.nodes for sid in nd.outs}

    def live(self, sinks: set[int], continuous_only: bool = False) -> set[int]:
        """Indices of the nodes whose outputs `sinks` (signal ids) depend on at this time,
        through direct-feedthrough inputs: everything else need not be computed."""
        live: set[int] = set()
        todo = list(sinks)
        while todo:
            nd = self.producer[todo.pop()]
            if nd.index in live or (continuous_only and nd.period != 0):
                continue
            live.add(nd.index)
            for port, sid in zip(nd.block.input_ports(), nd.ins):
                if port.feedthrough or nd.kind == "host":
                    todo.append(sid)
        return live

    def state_sinks(self) -> set[int]:
        sinks: set[int] = set()
        for nd in self.plan.stateful:
            sinks.update(nd.ins)
        return sinks

    def update_sinks(self) -> set[int]:
        sinks: set[int] = set()
        for nd in self.plan.discrete:
            sinks.update(nd.ins)
        return sinks

    # -- bookkeeping ---------------------------------------------------------------------------

    def fresh(self) -> str:
        self.counter += 1
        return f"_v{self.counter}"

    def emit(self, code: str) -> None:
        self.lines.append("    " * self.indent + code)

    def constant(self, column: np.ndarray) -> str:
        col = np.asarray(column)
        first = col.reshape(-1)[0] if col.size else 0.0
        if col.size <= 1 or np.all(col == first) and not (col.dtype.kind == "f" and np.isnan(first)):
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

    # -- arrays for fallback calls -------------------------------------------------------------

    def array_of(self, cells: Sequence[str], shape: tuple | None, dtype: str = "float") -> str:
        dt = {"float": "np.float64", "bool": "np.bool_", "int": "np.int64"}.get(dtype, "np.float64")
        if self.batch:  # cells may be literals (uniform over the batch): broadcast them to (N,)
            n = self.plan.n
            if not shape:
                return f"np.broadcast_to(np.asarray({cells[0]}, dtype={dt}), ({n},))"
            cols = ", ".join(f"np.broadcast_to({c}, ({n},))" for c in cells)
            return f"np.stack(({cols},), axis=1).astype({dt}, copy=False)"
        if not shape:
            return f"np.array(({cells[0]},), dtype={dt})"
        return f"np.array((({', '.join(cells)},),), dtype={dt})"

    def unpack(self, target: Sequence[str], value: str, shape: tuple | None) -> None:
        if self.batch:
            if not shape:
                self.emit(f"{target[0]} = {value}")
            else:
                self.emit(f"{', '.join(target)}, = {value}.T")
        else:
            if not shape:
                self.emit(f"{target[0]}, = {value}.tolist()")
            else:
                self.emit(f"{', '.join(target)}, = {value}[0].tolist()")

    # -- one block ---------------------------------------------------------------------------

    def node_globals(self, nd: Node) -> tuple[str, str]:
        key = f"_b{nd.index}"
        if key not in self.globals:
            self.globals[key] = nd.block
            self.globals[f"_p{nd.index}"] = nd.p
        return key, f"_p{nd.index}"

    def fallback_args(self, nd: Node, x_names: Sequence[str], what: str) -> str:
        ins = []
        ports = nd.block.input_ports()
        for i, sid in enumerate(nd.ins):
            s = self.plan.signals[sid]
            if what == "output" and not ports[i].feedthrough:
                ins.append("None")  # not computed yet at this point, and not read by contract
            else:
                ins.append(self.array_of(self.sig_cells[sid], s.shape, s.dtype))
        if nd.kind == "host":
            a, b = self.host_slices[nd.path]
            h = self.plan.inports[nd.path]
            ins = [self.array_of([f"HOST[{j}]" for j in range(a, b)], h.shape, h.dtype)]
        u = f"({', '.join(ins)},)" if ins else "()"
        x = self.array_of(list(x_names), nd.x_shape) if nd.x_shape is not None else "None"
        if nd.xd_shape is not None:
            a, b = self.xd_slices[nd.index]
            xd = self.array_of([f"XD[{j}]" for j in range(a, b)], nd.xd_shape)
        else:
            xd = "None"
        return f"{u}, {x}, {xd}"

    def block_code(self, nd: Node, what: str, x_names: Sequence[str], t: str) -> dict[str, list[str]] | None:
        """The result cells of `nd`'s `what`, from its hand-written ``emit_*`` method if it has
        one, else traced from its numpy method (engine/plan/tracegen.py); None for a block that
        declares it cannot be traced (`Block.untraced_reason`): its numpy method is called."""
        method = getattr(nd.block, f"emit_{what}", None)
        if method is not None and not (nd.kind == "host" and what == "output"):
            e = Emitter(self, nd, x_names, t, what)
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
        blk, p = self.node_globals(nd)
        args = self.fallback_args(nd, x_names, what)
        r = self.fresh()
        if what == "project":
            self.emit(f"{r} = {blk}.project({self.array_of(list(x_names), nd.x_shape)}, {p})")
            cells = [self.fresh() for _ in x_names]
            self.unpack(cells, r, nd.x_shape)
            return {"project": cells}
        self.emit(f"{r} = {blk}.{what}({t}, {args}, {p})")
        if what == "output":
            res = {}
            outs = nd.outs
            for j, sid in enumerate(outs):
                s = self.plan.signals[sid]
                cells = [self.fresh() for _ in range(s.size)]
                self.unpack(cells, r if len(outs) == 1 else f"{r}[{j}]", s.shape)
                res[f"out{j}"] = cells
            return res
        shape = nd.x_shape if what == "derivative" else nd.xd_shape
        cells = [self.fresh() for _ in range(_size(shape))]
        self.unpack(cells, r, shape)
        return {"dx" if what == "derivative" else "xd": cells}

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
            self.emit(f"{', '.join(xs)}{',' if nx else ''} = X" if nx else "pass")

        record_sids = {sid for _, sid in plan.record}
        # sampled blocks always run at their hits: observe() reads their held outputs later
        held = {sid for nd in plan.major if nd.period > 1 for sid in nd.outs}
        live_step = self.live(record_sids | held | self.state_sinks() | self.update_sinks())
        live_minor = self.live(self.state_sinks(), continuous_only=True)
        # step
        header("step")
        self.major_pass(xs, live_step)
        rec = self.record_cells()
        self.emit(f"rec = ({', '.join(rec)}{',' if rec else ''})")
        new = self.emit_updates_and_stages(xs, live_minor)
        xnext = f"({', '.join(new)},)" if new else "X"
        self.emit(f"return {xnext}, rec")
        out.append(f"def step({head}):\n" + "\n".join(self.lines))

        # record_now
        header("record_now")
        self.major_pass(xs, self.live(record_sids | held))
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


#: Signal elements above which no fused code is generated: the generator writes one line per
#: element, so 100,000 elements took 8-24 s and up to 2.9 GB to generate, against about 1 s for
#: the whole run interpreted (whose numpy operations take a vector at a time). Measured on
#: 2 cores: 11,000 elements 0.4 s, 41,000 1.5 s, 101,000 4.1 s of generation.
MAX_FUSED_ELEMENTS = 20_000


class CodeTooLarge(RuntimeError):
    """The plan's signals have more elements than `MAX_FUSED_ELEMENTS`: run it interpreted."""


def check_size(plan: Plan) -> None:
    """Raise `CodeTooLarge` if `plan` is too wide for generated code (see `MAX_FUSED_ELEMENTS`)."""
    elements = sum(s.size for s in plan.signals)
    if elements > MAX_FUSED_ELEMENTS:
        raise CodeTooLarge(f"the diagram's signals have {elements:,} elements; fused code (one line per "
                           f"element) is generated up to {MAX_FUSED_ELEMENTS:,}")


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
