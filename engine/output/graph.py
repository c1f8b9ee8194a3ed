"""Pictures of a block diagram: Graphviz DOT (rendered to SVG/PNG by ``dot``) and Mermaid.

`build_graph` turns a loaded `Diagram` into nodes (blocks with their type, key
parameters as written and their ports), wires (one per connected input, as written in
the YAML) and clusters (subsystems). Without ``expand`` a subsystem is one box whose
ports are its Inport/Outport names; with it, its blocks are drawn inside a cluster, its
Inport and Outport blocks as small interface nodes, and every level's wires are drawn.
A parameter passed through under its own name (``Ms: Ms``) is left out of a box. The wires
that close a loop (`feedback_wires`, found level by level) are drawn apart from the signal
flow, which runs left to right, or top to bottom when subsystems are expanded (`Flow`).

Port names come from the elaborated blocks (a Sum's ports depend on its signs), so a
diagram must be valid to be drawn. The graph is written out as DOT (`blockrun.engine.output.dot`)
or Mermaid (`blockrun.engine.output.mermaid`), both drawing a feedback wire dashed in
`FEEDBACK_COLOUR`; `blockrun.engine.output.picture` picks the format and renders the file.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..format.diagram import BlockSpec, Diagram
from ..plan.elaborate import elaborate
from ..base.errors import printable
from ..format.yamlio import LocDict

#: Key parameters shown in a block's box; the rest are counted.
MAX_PARAMS = 4
MAX_VALUE_CHARS = 28
#: A wire that closes a loop is drawn dashed in this colour, in DOT and Mermaid alike.
FEEDBACK_COLOUR = "#3a6fb0"


@dataclass
class Node:
    id: str                    # the block's path, e.g. controller.vertical.e_z
    name: str
    type: str
    kind: str                  # block | subsystem | inport | outport
    params: list[str] = field(default_factory=list)
    inputs: list[str] = field(default_factory=list)
    outputs: list[str] = field(default_factory=list)
    cluster: str = ""          # the path of the enclosing (expanded) subsystem, '' at the top


@dataclass
class Wire:
    src: str
    src_port: str | None       # None: the node has no port cells (an interface node)
    dst: str
    dst_port: str | None
    label: str = ""            # 'block.port' of a reference into a collapsed subsystem
    feedback: bool = False     # closes a loop: drawn against the signal flow (feedback_wires)

    def text(self) -> str:
        a = self.src_port or self.label or ""
        b = self.dst_port or ""
        return f"{a} → {b}" if a or b else ""


@dataclass
class Cluster:
    id: str
    label: str
    parent: str


@dataclass
class BlockGraph:
    name: str
    nodes: dict[str, Node] = field(default_factory=dict)
    wires: list[Wire] = field(default_factory=list)
    clusters: dict[str, Cluster] = field(default_factory=dict)


def _short(value: Any) -> str:
    if isinstance(value, LocDict) or isinstance(value, dict):
        text = "{…}"
    elif isinstance(value, list):
        flat = all(not isinstance(v, (list, dict)) for v in value)
        text = ("[" + ", ".join(str(v) for v in value) + "]") if flat and len(value) <= 4 else f"[{len(value)} items]"
    else:
        text = str(value).strip()
    text = printable(text)  # a value as written may hold a line break or a control character
    return text if len(text) <= MAX_VALUE_CHARS else text[:MAX_VALUE_CHARS - 1] + "…"


def passes_through(name: str, value: Any) -> bool:
    """True for a parameter set to the enclosing param of its own name (``Ms: Ms``): its label would
    say nothing, so the picture leaves it out."""
    return isinstance(value, str) and value.strip() == name


def _param_lines(spec: BlockSpec) -> list[str]:
    if spec.type == "Subsystem":   # what the subsystem is given: its param overrides
        given = spec.params.get("params")
        items = list(given.items()) if isinstance(given, dict) else []
    else:
        items = list(spec.params.items())
    items = [(k, v) for k, v in items if not passes_through(k, v)]
    lines = [f"{k} = {_short(v)}" for k, v in items[:MAX_PARAMS]]
    if len(items) > MAX_PARAMS:
        lines.append(f"(+{len(items) - MAX_PARAMS} more)")
    if spec.type == "Subsystem":
        ref = spec.params.get("diagram")
        lines.insert(0, "inline diagram" if isinstance(ref, dict) else printable(str(ref)))
    return lines


def _ports(d: Diagram, type_name: str) -> list[str]:
    return [n for n, s in d.blocks.items() if s.type == type_name]


class _Builder:
    def __init__(self, d: Diagram, expand: bool) -> None:
        self.expand = expand
        self.flat = {fb.path: fb for fb in elaborate(d).blocks}
        self.g = BlockGraph(d.name)

    def level(self, d: Diagram, prefix: str, cluster: str) -> None:
        inner = bool(prefix)
        for name, spec in d.blocks.items():
            path = prefix + name
            if spec.type == "Subsystem":
                sub = spec.sub
                assert sub is not None  # load() attaches every subsystem's diagram
                if self.expand:
                    self.g.clusters[path] = Cluster(path, f"{name}: Subsystem ({_param_lines(spec)[0]})", cluster)
                    self.level(sub, path + ".", path)
                else:
                    self.g.nodes[path] = Node(path, name, "Subsystem", "subsystem", _param_lines(spec),
                                              _ports(sub, "Inport"), _ports(sub, "Outport"), cluster)
            elif inner and spec.type in ("Inport", "Outport"):
                self.g.nodes[path] = Node(path, name, spec.type, spec.type.lower(), [], [], [], cluster)
            else:
                fb = self.flat[path]
                self.g.nodes[path] = Node(path, name, spec.type, "block", _param_lines(spec),
                                          [p.name for p in fb.block.input_ports()],
                                          [p.name for p in fb.block.output_ports()], cluster)
        first = len(self.g.wires)
        local: list[tuple[str, str]] = []    # each wire as written at this level: (block, block)
        for name, spec in d.blocks.items():
            local += self.wires_into(d, prefix, name, spec)
        # Loops are found level by level, as the diagram's author wrote them: at the top of
        # quad_fl the sensors feed the controller back, whatever path runs inside it.
        for i in feedback_wires(list(d.blocks), local):
            self.g.wires[first + i].feedback = True

    def wires_into(self, d: Diagram, prefix: str, name: str, spec: BlockSpec) -> list[tuple[str, str]]:
        """Add the wires into block ``name``; return them as (source block, ``name``) at this level."""
        if spec.inputs is None:
            return []
        local = []
        path = prefix + name
        node = self.g.nodes.get(path)
        if spec.type == "Subsystem":
            ports = _ports(spec.sub, "Inport")
        elif node is not None and node.kind == "outport":
            ports = ["in"]
        else:
            ports = node.inputs if node is not None else []
        pairs = list(zip(ports, spec.inputs)) if isinstance(spec.inputs, list) else list(spec.inputs.items())
        for port, ref in pairs:
            src, src_port, label = self.source(d, prefix, ref.text.split("."))
            if spec.type == "Subsystem" and self.expand:
                dst, dst_port = f"{path}.{port}", None      # the inner Inport node
            elif node is not None and node.kind == "outport":
                dst, dst_port = path, None
            else:
                dst, dst_port = path, port
            self.g.wires.append(Wire(src, src_port, dst, dst_port, label))
            local.append((ref.text.split(".")[0], name))
        return local

    def source(self, d: Diagram, prefix: str, parts: list[str]) -> tuple[str, str | None, str]:
        """The node and port a reference written at this level points at."""
        head = parts[0]
        spec = d.blocks[head]
        path = prefix + head
        if spec.type == "Subsystem":
            outs = _ports(spec.sub, "Outport")
            port = outs[0] if len(parts) == 1 else (parts[1] if len(parts) == 2 and parts[1] in outs else None)
            if self.expand:
                if port is not None:
                    return f"{path}.{port}", None, ""
                return self.source(spec.sub, path + ".", parts[1:])
            if port is not None:
                return path, port, ""
            return path, None, ".".join(parts[1:])
        node = self.g.nodes[path]
        if node.kind in ("inport", "outport"):
            return path, None, ""
        return path, (parts[1] if len(parts) > 1 else node.outputs[0]), ""


def feedback_wires(blocks: list[str], wires: list[tuple[str, str]]) -> set[int]:
    """The wires (indices into ``wires``, each ``(source, destination)``) that close a loop.

    A depth-first walk along the wires, from the blocks nothing feeds (sources, Inports) in
    diagram order, then from any block not yet reached (a loop with no source, like
    mass_spring's), finds every wire back into a block still on the walk's path. Without
    those wires the rest form no cycle, so they alone set the left-to-right order.
    """
    out: dict[str, list[int]] = {b: [] for b in blocks}
    for i, (src, _) in enumerate(wires):
        out[src].append(i)
    fed = {dst for _, dst in wires}
    roots = [b for b in blocks if b not in fed] + [b for b in blocks if b in fed]
    on_path: set[str] = set()
    done: set[str] = set()
    back: set[int] = set()
    for root in roots:
        if root in done:
            continue
        on_path.add(root)
        stack = [(root, iter(out[root]))]
        while stack:  # iterative: a long chain of blocks must not hit Python's recursion limit
            node, todo = stack[-1]
            i = next(todo, None)
            if i is None:
                stack.pop()
                on_path.discard(node)
                done.add(node)
                continue
            dst = wires[i][1]
            if dst in on_path:
                back.add(i)
            elif dst not in done:
                on_path.add(dst)
                stack.append((dst, iter(out[dst])))
    return back


def build_graph(d: Diagram, expand: bool = False) -> BlockGraph:
    """The picture's content: nodes, wires (feedback marked) and clusters of a loaded (valid) diagram."""
    b = _Builder(d, expand)
    b.level(d, "", "")
    return b.g


@dataclass(frozen=True)
class Flow:
    """Which way signals run in the picture, and so where wires meet the ports."""
    rankdir: str
    enter: str        # the side of an input port a wire enters (a Graphviz compass point)
    leave: str        # the side of an output port a wire leaves
    back: str         # the side a feedback wire leaves by, to run back against the flow
    interface: tuple[str, str]   # the shapes of an Inport and an Outport node
    spacing: str      # Graphviz nodesep (between boxes of a rank) and ranksep [inch]


#: Left to right, as a block diagram is drawn on paper: the default, one level at a time.
ACROSS = Flow("LR", "w", "e", "s", ("cds", "rarrow"), "nodesep=0.25, ranksep=0.5")
#: Top to bottom, for an expanded diagram: quad_fl's longest signal path runs through 46
#: boxes (blocks and interfaces), which left to right make a picture 8000 px wide; downwards
#: it is about 2000 px wide at 96 dpi, read by scrolling, with no text scaled down.
DOWN = Flow("TB", "n", "s", "e", ("invhouse", "invhouse"), "nodesep=0.15, ranksep=0.3")


def flow_of(g: BlockGraph) -> Flow:
    """The picture's flow: left to right, or top to bottom when subsystems are expanded."""
    return DOWN if g.clusters else ACROSS


def children(g: BlockGraph) -> dict[str, list[str]]:
    """The expanded subsystems (cluster ids) directly inside each cluster ('' for the top)."""
    out: dict[str, list[str]] = {}
    for c in g.clusters.values():
        out.setdefault(c.parent, []).append(c.id)
    return out
