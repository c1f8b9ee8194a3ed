"""The typed graph: a flat diagram with every signal's shape, dtype and unit, the blocks'
execution order and their sample periods resolved.

It is the stage between elaboration and binding (`type_graph`); it reads the flat blocks
and writes nothing into them: what a block needs later (its port shapes) is in the graph's
`port_shapes`, which `bind` hands to `Block.bind`.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

from ..base import limits
from ..base.errors import DiagramError, DiagramWarning
from ..model.block import INHERIT, PortShapes
from .elaborate import Endpoint, FlatBlock
from .shapes import infer_types
from .units import resolve_units, unit_warnings


@dataclass(frozen=True)
class TypedGraph:
    """A flat diagram, typed: indexes are those of `blocks` (elaboration order)."""

    blocks: tuple[FlatBlock, ...]
    order: tuple[int, ...]                # topological order (the pass at each step)
    shapes: dict[Endpoint, tuple]         # output endpoint -> () or (n,)
    dtypes: dict[Endpoint, str]           # output endpoint -> float | bool | int
    units: dict[Endpoint, str]            # output endpoint -> unit ("" unknown)
    port_shapes: tuple[PortShapes, ...]   # per block: its inputs' and outputs' shapes
    periods: tuple[int, ...]              # per block: 0 continuous, m >= 1 every m base steps
    warnings: tuple[DiagramWarning, ...]  # wires whose units disagree


def type_graph(blocks: list[FlatBlock], dt: float) -> TypedGraph:
    """Order, shapes, dtypes, units and periods (base step `dt` in seconds) of `blocks`."""
    order = _order(blocks)  # before shapes: a loop of gains has no shape to infer
    shapes, dtypes = infer_types(blocks)
    port_shapes = tuple(PortShapes(tuple(shapes[ep] for ep in fb.inputs),
                                   tuple(shapes[(fb.path, pt.name)] for pt in fb.block.output_ports()))
                        for fb in blocks)
    units = resolve_units(blocks, order)
    return TypedGraph(tuple(blocks), tuple(order), shapes, {k: dtypes.get(k, "float") for k in shapes},
                      units, port_shapes, tuple(_period(fb, dt) for fb in blocks),
                      tuple(unit_warnings(blocks, units)))


def _order(blocks: list[FlatBlock]) -> list[int]:
    """Topological order (edges only into feedthrough inputs), the smallest index first among
    the ready blocks (networkx's lexicographical order); a cycle is a located error."""
    index = {fb.path: i for i, fb in enumerate(blocks)}
    edges: dict[tuple[int, int], tuple[str, str]] = {}  # (i, j) -> (source port, feedthrough input)
    for j, fb in enumerate(blocks):
        for port, ep in zip(fb.block.input_ports(), fb.inputs):
            if port.feedthrough:
                edges.setdefault((index[ep[0]], j), (ep[1], port.name))
    after: list[list[int]] = [[] for _ in blocks]
    waits = [0] * len(blocks)
    for i, j in edges:
        after[i].append(j)
        waits[j] += 1
    ready = [j for j, w in enumerate(waits) if w == 0]
    heapq.heapify(ready)
    order = []
    while ready:
        i = heapq.heappop(ready)
        order.append(i)
        for j in after[i]:
            waits[j] -= 1
            if waits[j] == 0:
                heapq.heappush(ready, j)
    if len(order) < len(blocks):
        _loop_error(blocks, edges)
    return order


def _loop_error(blocks: list[FlatBlock], edges: dict[tuple[int, int], tuple[str, str]]) -> None:
    """Raise the located error naming one algebraic loop port by port (networkx finds it; it is
    imported only here, so a diagram without a loop never loads it)."""
    import networkx as nx

    g = nx.DiGraph()
    g.add_nodes_from(range(len(blocks)))
    g.add_edges_from(edges)
    cycle = nx.find_cycle(g)
    parts = [f"{blocks[i].path}.{edges[i, j][0]} -> {blocks[j].path}.{edges[i, j][1]}" for i, j in cycle]
    first = blocks[cycle[0][1]]
    dst_names = [p.name for p in first.block.input_ports()]
    dst = edges[cycle[0]][1]
    loc = first.input_locs[dst_names.index(dst)] if dst in dst_names else first.spec.loc
    raise DiagramError("algebraic loop: " + " -> ".join(parts), loc,
        hint="every block on this loop passes its input straight through; break it with a "
             "UnitDelay or an Integrator (their inputs have no direct feedthrough)")


def _period(fb: FlatBlock, dt: float) -> int:
    """0 for a continuous block, else its sample time in base steps (a located error if not whole)."""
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
