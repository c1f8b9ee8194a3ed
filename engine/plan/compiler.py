"""Compile an elaborated diagram into an immutable execution `Plan`.

Compilation resolves port types and shapes, checks every connection, orders the
blocks topologically (edges only into direct-feedthrough inputs, so a loop
through an integrator or a delay is legal and a loop of gains is an error that
names the loop port by port), resolves sample times against the base step,
allocates the state vectors and binds parameters into plain arrays.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import networkx as nx
import numpy as np

from ..model.block import INHERIT, NUMPY_DTYPES, Block, ShapeError, shape_text
from ..format.diagram import Diagram
from .elaborate import Elaborated, FlatBlock, elaborate
from ..base import limits
from ..base.errors import DiagramError, Location
from .layout import StateLayout
from ..model.params import numeric_fields
from ..model.solvers import SOLVER_NAMES, SOLVERS, Tableau, steps_in



@dataclass(frozen=True)
class Signal:
    id: int
    block: str
    port: str
    dtype: str
    shape: tuple

    @property
    def name(self) -> str:
        return f"{self.block}.{self.port}"

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1


@dataclass(frozen=True)
class HostInput:
    """A value set by the embedding host: a top-level Inport or a host-driven block."""

    name: str
    index: int
    shape: tuple
    dtype: str
    default: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Node:
    """One block in execution order, with everything bound for stepping."""

    index: int
    path: str
    type: str
    kind: str                      # "block", "host" (has a host input) or "outport" (top level)
    block: Block = field(repr=False)
    p: Any = field(repr=False)
    ins: tuple[int, ...]
    in_ports: tuple[str, ...]
    outs: tuple[int, ...]
    out_ports: tuple[str, ...]
    x_start: int                   # continuous state slice in the flat state (x_stop == x_start: none)
    x_stop: int
    x_shape: tuple | None
    xd_shape: tuple | None
    period: int                    # 0: continuous (every stage); m >= 1: sampled every m steps, held
    loc: Location = field(repr=False)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


@dataclass(frozen=True)
class Plan:
    """An immutable execution plan: what `Simulation` steps."""

    name: str
    diagram: Diagram = field(repr=False)
    nodes: tuple[Node, ...]
    major: tuple[Node, ...]        # every node, topological order (the pass at t_k)
    minor: tuple[Node, ...]        # continuous nodes only (intermediate solver stages)
    stateful: tuple[Node, ...]     # nodes with continuous state
    discrete: tuple[Node, ...]     # nodes with a discrete state
    projecting: tuple[Node, ...]   # nodes whose state is projected after each step
    signals: tuple[Signal, ...]
    nx: int
    x0: np.ndarray = field(repr=False)
    xd0: tuple = field(repr=False)
    n: int
    dt: float
    t_end: float
    n_steps: int
    solver: Tableau
    record: tuple[tuple[str, int], ...]
    inports: dict = field(repr=False)      # host input name (block path) -> HostInput
    outports: dict = field(repr=False)     # name -> signal id
    params: tuple = field(repr=False)      # evaluated top-level params, one dict per instance
    overrides: tuple = field(repr=False)
    names: dict = field(repr=False, default_factory=dict)  # signal name -> id (incl. subsystem outputs)
    layout: StateLayout = field(init=False, repr=False, compare=False)  # of a run's State (layout.py)

    def __post_init__(self) -> None:
        object.__setattr__(self, "layout", StateLayout.of(self))

    def outport_id(self, name: str) -> int:
        """Signal id read by the top-level Outport `name`, or else by the `record` column `name`
        (KeyError listing both)."""
        if name in self.outports:
            return self.outports[name]
        recorded = dict(self.record)
        if name in recorded:
            return recorded[name]
        raise KeyError(f"no top-level Outport or record column named {name!r}; outports: "
                       f"{', '.join(self.outports) or 'none'}; record: {', '.join(recorded) or 'none'}")

    def end_step(self, t_end: float | None) -> int:
        """The step index a run to `t_end` seconds ends at (None: the plan's t_end). A t_end that
        is not a finite number, or is beyond the 'steps' limit, is a ValueError that says so."""
        if t_end is None:
            return self.n_steps
        try:
            value = float(t_end)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"t_end must be a number of seconds, got {_short(t_end)}") from None
        if not math.isfinite(value):
            raise ValueError(f"t_end must be a finite number of seconds, got {value}")
        steps = value / self.dt
        if steps > limits.get("steps"):
            raise ValueError(f"t_end / dt = {steps:.3g} steps, more than {limits.get('steps'):,} steps; "
                             + limits.how_to_raise("steps"))
        return steps_in(value, self.dt)

    def host_value(self, name: str, value: Any) -> np.ndarray:
        """`value` for the host input `name`, checked and broadcast to (N, *shape) with its dtype."""
        if name not in self.inports:
            raise KeyError(f"no host input named {name!r}; inputs: {', '.join(self.inports) or 'none'}")
        h = self.inports[name]
        given = np.asarray(value) if not isinstance(value, (str, bytes)) else None
        if given is None or given.dtype.kind not in "biuf":  # None, text, objects: never a silent NaN
            raise TypeError(f"input {name!r} takes {h.dtype} numbers (shape {h.shape} per instance), "
                            f"got {type(value).__name__} {_short(value)}")
        try:
            arr = np.broadcast_to(given.astype(NUMPY_DTYPES[h.dtype]), (self.n, *h.shape))
        except ValueError:
            raise ValueError(f"input {name!r} takes shape {h.shape} (per instance), "
                             f"got {np.shape(value)}") from None
        return np.array(arr)

    def signal_id(self, name: str) -> int:
        """Signal id of 'block.port', 'block' (a single output) or a subsystem output 'sub.out'."""
        if name in self.names:
            return self.names[name]
        raise KeyError(f"no signal named {name!r}")


def _compat(src: str, dst: str) -> bool:
    if dst == "any" or src == "any" or src == dst:
        return True
    return dst == "float" and src == "int"


def _resolve_sim(d: Diagram, el: Elaborated, t_end: Any, dt: Any, solver: Any) -> tuple[float, float, int, str]:
    def value(key: str, given: Any, default: Any) -> float:
        raw = given if given is not None else d.sim_value(key, default)
        loc = Location("<command line>") if given is not None else d.sim_loc(key)
        if isinstance(raw, bool):
            raise DiagramError(f"simulation.{key} must be a number", loc)
        if isinstance(raw, str):
            v = el.scope.evaluate(raw, loc, what=f"simulation.{key}")
        elif isinstance(raw, (int, float)):
            v = raw
        else:
            raise DiagramError(f"simulation.{key} must be a number or an expression", loc)
        try:
            v = float(np.asarray(v)) if np.ndim(v) == 0 else math.nan
        except (OverflowError, TypeError, ValueError):  # an integer beyond a float's range
            v = math.nan
        if not math.isfinite(v):
            raise DiagramError(f"simulation.{key} must be a finite number", loc)
        return v

    dt_v = value("dt", dt, 1e-3)
    t_v = value("t_end", t_end, 10.0)
    if dt_v <= 0:
        raise DiagramError(f"simulation.dt must be positive, got {dt_v:g}",
                           d.sim_loc("dt") if dt is None else Location("<command line>"))
    if t_v < 0:
        raise DiagramError(f"simulation.t_end must be >= 0, got {t_v:g}",
                           d.sim_loc("t_end") if t_end is None else Location("<command line>"))
    steps = t_v / dt_v  # may overflow to inf (t_end 1e308, dt 5e-324): compared before int()
    if not steps <= limits.get("steps"):
        # point at what the file set: its t_end, else its dt (t_end came from the caller)
        where = (d.sim_loc("t_end") if t_end is None else d.sim_loc("dt") if dt is None
                 else Location("<command line>"))
        count = f"{steps:.3g} steps" if math.isfinite(steps) else "beyond any float (it overflows)"
        raise DiagramError(f"t_end / dt = {count}, more than {limits.get('steps'):,} steps", where,
                           hint="increase dt or shorten t_end; " + limits.how_to_raise("steps"))
    n_steps = steps_in(t_v, dt_v)
    sol = solver if solver is not None else d.sim_value("solver", "rk4")
    if sol not in SOLVER_NAMES:
        raise DiagramError(f"unknown solver {sol!r}", Location("<command line>"),
                           hint="solvers: " + ", ".join(SOLVER_NAMES))
    return t_v, dt_v, n_steps, sol


def _loop_shape_error(fb: FlatBlock, port: str, assumed: tuple, actual: tuple, shapes: dict,
                      by_path: dict[str, FlatBlock]) -> DiagramError:
    """A loop's output was taken as `assumed` (to break the loop) but is `actual`: point at the
    reference that brings a signal of the actual shape in, found by walking upstream along
    inputs of that shape to the block that makes it (whose own inputs do not have it)."""
    seen, here = {fb.path}, fb
    while True:
        feeds = [(i, ep) for i, ep in enumerate(here.inputs) if shapes.get(ep) == actual]
        step = next(((i, ep) for i, ep in feeds if ep[0] not in seen), None)
        if step is None:
            break
        i, ep = step
        source = by_path[ep[0]]
        if not any(shapes.get(e) == actual for e in source.inputs):  # it makes the shape: entered here
            entry = f"{here.path}.{here.block.input_ports()[i].name}"
            return DiagramError(
                f"'{fb.path}.{port}' was taken to be a {shape_text(assumed)} to break a loop, but the "
                f"{shape_text(actual)} '{ep[0]}.{ep[1]}' reaches it through this input", here.input_locs[i],
                path=entry, hint=f"pick one element before it enters (a Selector or Demux of "
                                 f"'{ep[0]}.{ep[1]}'), or, if the loop is meant to carry a "
                                 f"{shape_text(actual)}, give its Integrator or UnitDelay an 'initial' "
                                 f"of that shape (e.g. {[0] * actual[0] if actual else 0})")
        seen.add(source.path)
        here = source
    return DiagramError(f"output '{port}' was assumed to be a {shape_text(assumed)} to break a loop, but its "
                        f"inputs make it a {shape_text(actual)}", fb.spec.loc, path=fb.path,
                        hint="give the Integrator or UnitDelay in the loop an 'initial' of the loop's shape")


def _infer(blocks: list[FlatBlock]) -> tuple[dict, dict]:
    """Shapes and dtypes of every output endpoint, by fixed-point iteration."""
    shapes: dict[tuple, tuple | None] = {}
    dtypes: dict[tuple, str] = {}
    for fb in blocks:
        for port in fb.block.output_ports():
            shapes[(fb.path, port.name)] = None

    def ins_of(fb: FlatBlock) -> list:
        return [shapes.get(ep) for ep in fb.inputs]

    def set_outs(fb: FlatBlock, outs: Sequence) -> bool:
        changed = False
        ports = fb.block.output_ports()
        if len(outs) != len(ports):
            raise DiagramError(f"internal error: {fb.spec.type}.infer_shapes returned {len(outs)} shapes "
                               f"for {len(ports)} outputs", fb.spec.loc, path=fb.path)
        for port, s in zip(ports, outs):
            key = (fb.path, port.name)
            if s is not None and shapes[key] is None:
                s = tuple(int(v) for v in s)
                if len(s) > 1 or (s and s[0] < 1):
                    raise DiagramError(f"output '{port.name}' would be {shape_text(s)}; signals are scalars "
                                       f"or vectors of 1 or more elements", fb.spec.loc, path=fb.path)
                if s and s[0] > limits.get("signal_size"):
                    raise DiagramError(f"output '{port.name}' would have {s[0]:,} elements, more than "
                                       f"{limits.get('signal_size'):,}", fb.spec.loc, path=fb.path,
                                       hint=limits.how_to_raise("signal_size"))
                shapes[key] = s
                changed = True
        return changed

    def infer(fb: FlatBlock, ins: list) -> list:
        try:
            return fb.block.infer_shapes(ins)
        except ShapeError as exc:
            ports = fb.block.input_ports()
            names = [p.name for p in ports]
            loc = fb.input_locs[names.index(exc.port)] if exc.port in names else fb.spec.loc
            where = f"{fb.path}.{exc.port}" if exc.port else fb.path
            raise DiagramError(exc.message, loc, path=where, hint=exc.hint) from None

    by_path = {fb.path: fb for fb in blocks}
    pending = list(blocks)
    while pending:
        progress = False
        for fb in pending:
            if set_outs(fb, infer(fb, ins_of(fb))):
                progress = True
        pending = [fb for fb in pending if any(shapes[(fb.path, p.name)] is None for p in fb.block.output_ports())]
        if pending and not progress:
            for fb in pending:
                if set_outs(fb, fb.block.fallback_shapes()):
                    progress = True
                    break
            if not progress:
                fb = pending[0]
                raise DiagramError("cannot determine the shape of this block's outputs: its inputs depend "
                                   "on it through a loop", fb.spec.loc, path=fb.path,
                                   hint="give the Integrator or UnitDelay in the loop an 'initial' value of "
                                        "the loop's shape (e.g. [0, 0, 0] for a vector of 3)")
    # final check with every input known: the fixed point must be consistent
    for fb in blocks:
        ins = ins_of(fb)
        ports = fb.block.input_ports()
        for i, (port, s, ep) in enumerate(zip(ports, ins, fb.inputs)):
            if port.shape is not None and tuple(port.shape) != s:
                raise DiagramError(f"input '{port.name}' expects a {shape_text(tuple(port.shape))}, "
                                   f"but '{ep[0]}.{ep[1]}' is a {shape_text(s)}", fb.input_locs[i],
                                   path=f"{fb.path}.{port.name}",
                                   hint="use Mux/Demux/Selector to build or pick elements")
        outs = infer(fb, ins)
        for port, s in zip(fb.block.output_ports(), outs):
            have = shapes[(fb.path, port.name)]
            if s is not None and tuple(s) != have:
                raise _loop_shape_error(fb, port.name, have, tuple(s), shapes, by_path)
        fb.block.in_shapes = list(ins)
        fb.block.out_shapes = [shapes[(fb.path, p.name)] for p in fb.block.output_ports()]
    # dtypes (in order of dependence for "any" outputs, by repeated passes)
    for _ in range(len(blocks) + 1):
        changed = False
        for fb in blocks:
            for port in fb.block.output_ports():
                key = (fb.path, port.name)
                if key in dtypes:
                    continue
                if port.dtype != "any":
                    dtypes[key] = port.dtype
                elif fb.spec.type == "Inport":
                    dtypes[key] = fb.model.dtype
                elif fb.inputs and fb.inputs[0] in dtypes:
                    dtypes[key] = dtypes[fb.inputs[0]]
                else:
                    continue
                changed = True
        if not changed:
            break
    for fb in blocks:
        for i, (port, ep) in enumerate(zip(fb.block.input_ports(), fb.inputs)):
            src = dtypes.get(ep, "float")
            if not _compat(src, port.dtype):
                hint = ("make a bool with Compare or Logic" if port.dtype == "bool" else
                        "turn a bool into numbers with Switch (on_true: 1, on_false: 0)")
                raise DiagramError(f"input '{port.name}' expects {port.dtype}, but '{ep[0]}.{ep[1]}' is {src}",
                                   fb.input_locs[i], path=f"{fb.path}.{port.name}", hint=hint)
    return shapes, dtypes


def _order(blocks: list[FlatBlock]) -> list[int]:
    g = nx.DiGraph()
    index = {fb.path: i for i, fb in enumerate(blocks)}
    g.add_nodes_from(range(len(blocks)))
    for j, fb in enumerate(blocks):
        for port, ep in zip(fb.block.input_ports(), fb.inputs):
            if port.feedthrough:
                i = index[ep[0]]
                if not g.has_edge(i, j):
                    g.add_edge(i, j, src=ep[1], dst=port.name)
    try:
        return list(nx.lexicographical_topological_sort(g))
    except nx.NetworkXUnfeasible:
        cycle = nx.find_cycle(g)
        parts = []
        for i, j in cycle:
            e = g.edges[i, j]
            parts.append(f"{blocks[i].path}.{e['src']} -> {blocks[j].path}.{e['dst']}")
        first = blocks[cycle[0][1]]
        dst_names = [p.name for p in first.block.input_ports()]
        dst = g.edges[cycle[0]]["dst"]
        loc = first.input_locs[dst_names.index(dst)] if dst in dst_names else first.spec.loc
        raise DiagramError("algebraic loop: " + " -> ".join(parts), loc,
            hint="every block on this loop passes its input straight through; break it with a "
                 "UnitDelay or an Integrator (their inputs have no direct feedthrough)") from None


def _period(fb: FlatBlock, dt: float) -> int:
    ts = fb.block.sample_time()
    if ts is None:
        return 1 if getattr(fb.block, "holds_within_step", False) else 0
    ts = float(ts)
    if ts == INHERIT:
        return 1
    if not ts > 0:
        raise DiagramError(f"sample_time must be positive or -1 (the base step), got {ts:g}",
                           fb.spec.param_loc("sample_time"), path=fb.path)
    if not ts / dt <= limits.get("steps"):  # also catches an infinite ratio
        raise DiagramError(f"sample time {ts:g} s is more than {limits.get('steps'):,} steps of dt = {dt:g} s",
                           fb.spec.param_loc("sample_time"), path=fb.path,
                           hint="a sampled block holds its value between samples; use a sample time "
                                "within the run, or -1 for every step")
    m = round(ts / dt)
    if m < 1 or abs(m * dt - ts) > 1e-9 * max(ts, dt):
        lo = max(1, math.floor(ts / dt)) * dt
        raise DiagramError(f"sample time {ts:g} s is not a whole multiple of the step dt = {dt:g} s",
                           fb.spec.param_loc("sample_time"), path=fb.path,
                           hint=f"use a multiple of dt such as {lo:g} or {lo + dt:g}, or change dt")
    return m


def _bind(fbs: list[list[FlatBlock]], i: int, n: int, dt: float) -> Any:
    """Bind block i's params across the n batch instances."""
    fb0 = fbs[0][i]
    cls = type(fb0.block)
    numeric = numeric_fields(cls.Params)
    for inst in range(1, n):
        fbi = fbs[inst][i]
        for name in cls.Params.model_fields:
            if name not in numeric and getattr(fbi.model, name) != getattr(fb0.model, name):
                raise DiagramError(f"parameter '{name}' differs between batch instances; only numeric "
                                   "parameters can vary in a batch", fb0.spec.param_loc(name), path=fb0.path,
                                   hint="run the variants as separate simulations")
    values = {}
    for name in numeric:
        rows = [getattr(fbs[k][i].model, name) for k in range(n)]
        if any(r is None for r in rows):
            if not all(r is None for r in rows):
                raise DiagramError(f"parameter '{name}' is set in some batch instances but not others",
                                   fb0.spec.param_loc(name), path=fb0.path)
            continue
        try:
            values[name] = np.stack([np.asarray(r, dtype=float) for r in rows])
        except ValueError:
            raise DiagramError(f"parameter '{name}' has different shapes in different batch instances",
                               fb0.spec.param_loc(name), path=fb0.path) from None
    try:
        return fb0.block.bind(values, n, dt)
    except ValueError as exc:
        param = getattr(exc, "param", None)  # the param the error is about, when the block names one
        loc = fb0.spec.param_loc(param) if isinstance(param, str) else fb0.spec.loc
        hint = getattr(exc, "hint", "")
        raise DiagramError(f"{fb0.spec.type}: {exc}", loc, path=fb0.path,
                           hint=hint if isinstance(hint, str) else "") from None


def compile(diagram: Diagram, *, params: dict[str, Any] | None = None,
            batch: int | Sequence[dict[str, Any]] | None = None,
            t_end: Any = None, dt: Any = None, solver: str | None = None) -> Plan:
    """Validate and compile `diagram` into a `Plan`.

    `params` overrides top-level params (``"k1_z"``) or block parameters
    (``"ctl.gain.gain"``) for every instance; `batch` is a number of identical
    instances or a list of per-instance override dicts (applied on top of `params`).
    """
    base = dict(params or {})
    if batch is None:
        instances = [base]
    elif isinstance(batch, int) and not isinstance(batch, bool):
        if batch < 1:
            raise DiagramError("batch size must be at least 1", Location("<api>"))
        limits.check_instances(batch, Location("<api>"), "batch")
        instances = [base] * batch
    else:
        if hasattr(batch, "__len__"):
            limits.check_instances(len(batch), Location("<api>"), "batch")
        instances = [{**base, **b} for b in batch]  # (keeps the keys' objects: an Origin says where)
        if not instances:
            raise DiagramError("batch is empty", Location("<api>"))
    n = len(instances)
    cache: dict[tuple, Elaborated] = {}
    els: list[Elaborated] = []
    for ov in instances:
        key = tuple(sorted((k, repr(v)) for k, v in ov.items()))
        if key not in cache:
            cache[key] = elaborate(diagram, ov)
        els.append(cache[key])
    el0 = els[0]
    t_v, dt_v, n_steps, sol = _resolve_sim(diagram, el0, t_end, dt, solver)
    blocks = el0.blocks
    order = _order(blocks)  # before shapes: a loop of gains has no shape to infer
    shapes, dtypes = _infer(blocks)

    signals: list[Signal] = []
    sig_of: dict[tuple, int] = {}
    for fb in blocks:
        for port in fb.block.output_ports():
            key = (fb.path, port.name)
            sig_of[key] = len(signals)
            signals.append(Signal(len(signals), fb.path, port.name, dtypes.get(key, "float"), shapes[key]))

    host: dict[str, HostInput] = {}
    x_pos = 0
    x0_parts: list[np.ndarray] = []
    xd0: list[Any] = [None] * len(blocks)
    nodes_by_index: dict[int, Node] = {}
    fbs_all = [el.blocks for el in els]
    for i, fb in enumerate(blocks):
        p = _bind(fbs_all, i, n, dt_v)
        blk = fb.block
        xs = blk.state_shape()
        start = x_pos
        if xs is not None:
            xs = tuple(xs)
            size = int(np.prod(xs)) if xs else 1
            try:
                init = np.broadcast_to(np.asarray(blk.initial_state(p), dtype=float), (n, *xs))
            except ValueError:
                raise DiagramError(f"initial state does not fit the state's shape {xs}", fb.spec.loc,
                                   path=fb.path, hint="give 'initial' the shape of the block's output") from None
            x0_parts.append(init.reshape(n, size))
            x_pos += size
        xds = blk.dstate_shape()
        if xds is not None:
            xds = tuple(xds)
            try:
                xd0[i] = np.array(np.broadcast_to(np.asarray(blk.initial_dstate(p), dtype=float), (n, *xds)))
            except ValueError:
                raise DiagramError(f"initial discrete state does not fit its shape {xds}", fb.spec.loc,
                                   path=fb.path) from None
        kind = "block"
        hp = blk.host_input()
        if hp is not None:
            kind = "host"
            if blk.input_ports():
                raise DiagramError("internal error: a block with a host input cannot have diagram inputs",
                                   fb.spec.loc, path=fb.path)
            dtype = NUMPY_DTYPES.get(hp.dtype, np.float64)
            shape = tuple(hp.shape or ())
            try:
                default = np.array(np.broadcast_to(np.asarray(blk.host_default(p)), (n, *shape)), dtype=dtype)
            except ValueError:
                raise DiagramError(f"the default value does not fit the host input's shape {shape}",
                                   fb.spec.loc, path=fb.path) from None
            host[fb.path] = HostInput(fb.path, i, shape, hp.dtype, default)
        elif fb.top_port:
            kind = "outport"
        nodes_by_index[i] = Node(
            index=i, path=fb.path, type=fb.spec.type, kind=kind, block=blk, p=p,
            ins=tuple(sig_of[ep] for ep in fb.inputs), in_ports=tuple(pt.name for pt in blk.input_ports()),
            outs=tuple(sig_of[(fb.path, pt.name)] for pt in blk.output_ports()),
            out_ports=tuple(pt.name for pt in blk.output_ports()),
            x_start=start, x_stop=x_pos, x_shape=xs, xd_shape=xds, period=_period(fb, dt_v),
            loc=fb.spec.loc)
    nodes = tuple(nodes_by_index[i] for i in order)
    x0 = np.concatenate(x0_parts, axis=1) if x0_parts else np.zeros((n, 0))
    outports = {fb.path: sig_of[fb.inputs[0]] for fb in blocks if fb.top_port and fb.spec.type == "Outport"}
    record = tuple((col, sig_of[ep]) for col, ep, _ in el0.record)
    names = {s.name: s.id for s in signals}
    by_block: dict[str, list[int]] = {}
    for sig in signals:
        by_block.setdefault(sig.block, []).append(sig.id)
    for blk, ids in by_block.items():
        if len(ids) == 1:  # a block with one output is also named by the block alone
            names.setdefault(blk, ids[0])
    for alias, ep in el0.aliases.items():
        names.setdefault(alias, sig_of[ep])
    return Plan(
        name=diagram.name, diagram=diagram, nodes=nodes, major=nodes,
        minor=tuple(nd for nd in nodes if nd.period == 0),
        stateful=tuple(nd for nd in nodes if nd.x_shape is not None),
        discrete=tuple(nd for nd in nodes if nd.xd_shape is not None),
        projecting=tuple(nd for nd in nodes if nd.x_shape is not None and nd.block.has_project),
        signals=tuple(signals), nx=x_pos, x0=x0, xd0=tuple(xd0), n=n, dt=dt_v, t_end=t_v,
        n_steps=n_steps, solver=SOLVERS[sol], record=record, inports=host, outports=outports,
        params=tuple(el.params for el in els), overrides=tuple(instances), names=names)


def compile_file(path: str, **kw: Any) -> Plan:
    from ..format.diagram import load
    return compile(load(path), **kw)
