"""The automatic layout of a diagram level: a layered (Sugiyama) layout, left to right by signal flow.

1. Layers: each block in the column of its longest path from a block nothing feeds (the wires
   that close loops left out); a block nothing feeds but an Inport one column before the first
   block it feeds; the Outports in the last column.
2. A wire spanning several columns passes each column between them at a waypoint of its own
   (one per output port and column, shared by the wires of that port), so it is drawn between
   the blocks of the columns it crosses, never through one.
3. Crossings: the order in each column is improved by barycentre sweeps, down and up (each
   block or waypoint at the mean place of its neighbours' ports in the column before or after),
   keeping the order with the fewest crossings between neighbouring columns.
4. Each column is stacked top-down in that order; a waypoint takes a thin row.

`route_layout` gives the positions and each long wire's waypoints; the wires that close loops
are drawn by the page below the blocks.
"""
from __future__ import annotations

from typing import Any, Hashable, NamedTuple

from ...output.graph import feedback_wires

#: Canvas geometry [canvas units, the unit of ``layout:``].
BLOCK_WIDTH = 120
COLUMN_GAP = 80
ROW_GAP = 30
#: The height a waypoint takes in its column, and the gap after it.
LANE = 14
#: The barycentre sweeps tried (down and up count as one).
SWEEPS = 12

Node = Hashable


def _layers(names: list[str], forward: list[tuple[str, str]], first: set[str], last: list[str]) -> dict[str, int]:
    layer = {n: 0 for n in names}
    for _ in range(len(names)):  # longest path on a DAG: at most len(names) relaxations
        changed = False
        for a, b in forward:
            if layer[b] < layer[a] + 1:
                layer[b] = layer[a] + 1
                changed = True
        if not changed:
            break
    fed = {b for _, b in forward}
    for n in names:   # a source that is not an Inport: just before what it feeds
        targets = [layer[b] for a, b in forward if a == n]
        if n not in fed and n not in first and targets:
            layer[n] = max(min(targets) - 1, 0)
    if last:
        top = max(layer.values())
        end = top + (1 if any(layer[n] == top for n in names if n not in last) else 0)
        for n in last:
            layer[n] = end
    return layer


class _Graph:
    """The layered graph: blocks and waypoints by column, and the edges between neighbouring
    columns with the port row at each end (a fraction of the node's height)."""

    def __init__(self, layer: dict[str, int], nets: dict[tuple[str, Any], list[tuple[int, str, float]]],
                 names: list[str]) -> None:
        self.columns: dict[int, list[Node]] = {}
        for n in names:
            self.columns.setdefault(layer[n], []).append(n)
        self.edges: list[tuple[Node, Node, float, float]] = []
        self.waypoints: dict[int, list[Node]] = {}   # wire index -> its waypoints, left to right
        self.layer: dict[Node, int] = dict(layer)
        for (src, port_row), targets in nets.items():
            start = layer[src]
            far = max(layer[t] for _, t, _ in targets)
            chain = []
            for col in range(start + 1, far):
                node = ("~", src, port_row, col)
                self.columns.setdefault(col, []).append(node)
                self.layer[node] = col
                chain.append(node)
            prev, prev_row = src, port_row
            for node in chain:
                self.edges.append((prev, node, prev_row, 0.5))
                prev, prev_row = node, 0.5
            for index, target, in_row in targets:
                via = chain[:layer[target] - start - 1]
                self.waypoints[index] = via
                self.edges.append((via[-1] if via else src, target, 0.5 if via else port_row, in_row))

    def crossings(self, order: dict[Node, float]) -> int:
        by_col: dict[int, list[tuple[float, float]]] = {}
        for a, b, ra, rb in self.edges:
            by_col.setdefault(self.layer[a], []).append((order[a] + ra, order[b] + rb))
        total = 0
        for ends in by_col.values():
            for i in range(len(ends)):
                for j in range(i + 1, len(ends)):
                    if (ends[i][0] - ends[j][0]) * (ends[i][1] - ends[j][1]) < 0:
                        total += 1
        return total

    def sweep(self, order: dict[Node, float], down: bool) -> None:
        cols = sorted(self.columns)
        for col in (cols[1:] if down else list(reversed(cols[:-1]))):
            near: dict[Node, list[float]] = {}
            for a, b, ra, rb in self.edges:
                if down and self.layer[b] == col:
                    near.setdefault(b, []).append(order[a] + ra)
                elif not down and self.layer[a] == col:
                    near.setdefault(a, []).append(order[b] + rb)
            members = self.columns[col]
            members.sort(key=lambda n: (sum(near[n]) / len(near[n]) if n in near else order[n]))
            for i, n in enumerate(members):
                order[n] = i


class Layout(NamedTuple):
    """A level laid out: each block's position, the waypoints of each wire (by index) that spans
    columns, and the crossings between neighbouring columns before and after the sweeps."""

    positions: dict[str, tuple[int, int]]
    routes: dict[int, list[tuple[int, int]]]
    crossings_before: int
    crossings: int


def route_layout(names: list[str], wires: list[tuple[str, str]], heights: dict[str, int],
                 last: list[str] = (), widths: dict[str, int] | None = None, first: list[str] = (),
                 ports: list[tuple[float, float]] | None = None, sweeps: int = SWEEPS) -> Layout:
    """The level's `Layout` (see the module doc). `ports` gives, per wire, the row of its output
    and input port as a fraction of the block's height."""
    widths = widths or {}
    inside = [i for i, (a, b) in enumerate(wires) if a in heights and b in heights]
    back = {inside[k] for k in feedback_wires(names, [wires[i] for i in inside])}
    forward = [i for i in inside if i not in back and wires[i][0] != wires[i][1]]
    layer = _layers(names, [wires[i] for i in forward], set(first), list(last))
    nets: dict[tuple[str, Any], list[tuple[int, str, float]]] = {}
    for i in forward:
        a, b = wires[i]
        out_row, in_row = ports[i] if ports else (0.5, 0.5)
        nets.setdefault((a, out_row), []).append((i, b, in_row))
    graph = _Graph(layer, nets, names)
    order: dict[Node, float] = {}
    for members in graph.columns.values():
        for i, n in enumerate(members):
            order[n] = i
    best, fewest = dict(order), graph.crossings(order)
    before = fewest
    for k in range(sweeps):
        graph.sweep(order, down=k % 2 == 0)
        count = graph.crossings(order)
        if count < fewest:
            best, fewest = dict(order), count
    return Layout(*_coordinates(graph, best, heights, widths), before, fewest)


def _coordinates(graph: _Graph, order: dict[Node, float], heights: dict[str, int], widths: dict[str, int]
                 ) -> tuple[dict[str, tuple[int, int]], dict[int, list[tuple[int, int]]]]:
    pos: dict[str, tuple[int, int]] = {}
    lanes: dict[Node, tuple[int, int, int]] = {}   # waypoint -> (left, right, y)
    left = 20
    for col in sorted(graph.columns):
        members = sorted(graph.columns[col], key=lambda n: order[n])
        width = max((widths.get(n, BLOCK_WIDTH) for n in members if isinstance(n, str)), default=LANE)
        y = 20
        for n in members:
            if isinstance(n, str):
                pos[n] = (left, y)
                y += heights[n] + ROW_GAP
            else:
                lanes[n] = (left, left + width, y + LANE // 2 - ROW_GAP // 2)
                y += LANE
        left += width + COLUMN_GAP
    routes = {}
    for index, via in graph.waypoints.items():
        if via:
            routes[index] = [pt for n in via for pt in ((lanes[n][0], lanes[n][2]), (lanes[n][1], lanes[n][2]))]
    return pos, routes


def layered_layout(names: list[str], wires: list[tuple[str, str]], heights: dict[str, int],
                   last: list[str] = (), widths: dict[str, int] | None = None) -> dict[str, tuple[int, int]]:
    """The positions of `route_layout`, without the waypoints."""
    return route_layout(names, wires, heights, last, widths).positions
