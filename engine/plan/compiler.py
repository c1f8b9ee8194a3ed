"""Compile a diagram into an immutable execution `Plan`, as a pipeline of pure stages.

    Diagram --elaborate--> flat diagram --type_graph--> typed graph --bind_nodes--> Plan
    (format)   (plan.elaborate)         (plan.typed: order, shapes,  (plan.bind)   (plan.plan)
                                         dtypes, units, periods)

Elaboration evaluates params and flattens subsystems into `FlatBlock`s; the typed graph
orders the blocks topologically (edges only into direct-feedthrough inputs, so a loop
through an integrator or a delay is legal and a loop of gains is an error that names the
loop port by port), infers every signal's shape, dtype and unit and resolves sample times
against the base step; binding turns params into plain arrays and allocates the state.
No stage writes into a block: a block after compile is as the elaborator made it, and the
same flat blocks compile again to the same plan.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..base import limits
from ..base.errors import DiagramError, Location
from ..format.diagram import Diagram, load
from ..model.solvers import SOLVERS
from .bind import bind_nodes
from .batchelab import elaborate_batch
from .elaborate import Elaborated
from .plan import HostInput, Node, Plan, Signal
from .settings import resolve_settings
from .typed import TypedGraph, type_graph

__all__ = ["HostInput", "Node", "Plan", "Signal", "compile", "compile_file", "plan_from"]


def _instances(params: dict[str, Any] | None, batch: int | Sequence[dict[str, Any]] | None) -> list[dict]:
    """The override dict of every batch instance (`params` under each)."""
    base = dict(params or {})
    if batch is None:
        return [base]
    if isinstance(batch, int) and not isinstance(batch, bool):
        if batch < 1:
            raise DiagramError("batch size must be at least 1", Location("<api>"))
        limits.check_instances(batch, Location("<api>"), "batch")
        return [base] * batch
    if hasattr(batch, "__len__"):
        limits.check_instances(len(batch), Location("<api>"), "batch")
    instances = [{**base, **b} for b in batch]  # (keeps the keys' objects: an Origin says where)
    if not instances:
        raise DiagramError("batch is empty", Location("<api>"))
    return instances


def compile(diagram: Diagram, *, params: dict[str, Any] | None = None,
            batch: int | Sequence[dict[str, Any]] | None = None,
            t_end: Any = None, dt: Any = None, solver: str | None = None) -> Plan:
    """Validate and compile `diagram` into a `Plan`.

    `params` overrides top-level params (``"k1_z"``) or block parameters
    (``"ctl.gain.gain"``) for every instance; `batch` is a number of identical
    instances or a list of per-instance override dicts (applied on top of `params`).
    """
    instances = _instances(params, batch)
    return plan_from(diagram, elaborate_batch(diagram, instances), instances, t_end=t_end, dt=dt, solver=solver)


def plan_from(diagram: Diagram, els: Sequence[Elaborated], instances: Sequence[dict], *,
              t_end: Any = None, dt: Any = None, solver: str | None = None) -> Plan:
    """The stages after elaboration: `els` (one elaborated `diagram` per batch instance, made
    with the overrides `instances`) typed, bound and assembled into a Plan. Reads `els` and
    writes nothing into them, so the same flat blocks give the same plan every time."""
    n = len(els)
    el0 = els[0]
    settings = resolve_settings(diagram, el0, t_end, dt, solver)
    graph = type_graph(el0.blocks, settings.dt)
    signals = _signals(graph)
    sig_of = {(s.block, s.port): s.id for s in signals}
    bound = bind_nodes(graph, [el.blocks for el in els], n, settings.dt, sig_of)
    nodes = bound.nodes
    blocks = graph.blocks
    outports = {fb.path: sig_of[fb.inputs[0]] for fb in blocks if fb.top_port and fb.spec.type == "Outport"}
    record = tuple((col, sig_of[ep]) for col, ep, _ in el0.record)
    stated = diagram.record_units or {}
    return Plan(
        name=diagram.name, nodes=nodes, major=nodes,
        minor=tuple(nd for nd in nodes if nd.period == 0),
        stateful=tuple(nd for nd in nodes if nd.x_shape is not None),
        discrete=tuple(nd for nd in nodes if nd.xd_shape is not None),
        projecting=tuple(nd for nd in nodes if nd.x_shape is not None and nd.block.has_project),
        signals=signals, nx=bound.nx, x0=bound.x0, xd0=bound.xd0, n=n, dt=settings.dt, t_end=settings.t_end,
        n_steps=settings.n_steps, solver=SOLVERS[settings.solver], record=record, inports=bound.host,
        outports=outports, params=tuple(el.params for el in els), overrides=tuple(instances),
        names=_names(signals, el0, sig_of), source=diagram.file,
        record_units={col: stated.get(col) or signals[sid].unit for col, sid in record},
        warnings=graph.warnings, seeds=_seeds(nodes, n))


def _seeds(nodes: Sequence[Node], n: int) -> dict[str, tuple[int, ...]]:
    """The noise seed of every block with a `seed` param, by path: one int per instance."""
    out = {}
    for nd in nodes:
        if "seed" in type(nd.block.params).model_fields:
            value = getattr(nd.p, "seed", None)
            arr = np.asarray(nd.block.params.seed if value is None else value).reshape(-1)
            out[nd.path] = tuple(int(v) for v in np.broadcast_to(arr, (n,)))
    return out


def _signals(graph: TypedGraph) -> tuple[Signal, ...]:
    """Every block output as a numbered `Signal`, in the blocks' elaboration order."""
    signals: list[Signal] = []
    for fb in graph.blocks:
        for port in fb.block.output_ports():
            key = (fb.path, port.name)
            signals.append(Signal(len(signals), fb.path, port.name, graph.dtypes[key], graph.shapes[key],
                                  graph.units[key]))
    return tuple(signals)


def _names(signals: Sequence[Signal], el: Elaborated, sig_of: dict) -> dict[str, int]:
    """Signal name -> id: 'block.port', 'block' for a block's only output, subsystem aliases."""
    names = {s.name: s.id for s in signals}
    by_block: dict[str, list[int]] = {}
    for sig in signals:
        by_block.setdefault(sig.block, []).append(sig.id)
    for blk, ids in by_block.items():
        if len(ids) == 1:  # a block with one output is also named by the block alone
            names.setdefault(blk, ids[0])
    for alias, ep in el.aliases.items():
        names.setdefault(alias, sig_of[ep])
    return names


def compile_file(path: str, **kw: Any) -> Plan:
    """`compile` of the diagram file at `path` (keywords as for `compile`)."""
    return compile(load(path), **kw)
