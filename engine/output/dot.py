"""Graphviz DOT text of a diagram's picture (`to_dot`), and rendering it to SVG or PNG (`run_dot`).

One node per block (an HTML-like table: its ports beside or above and below its name, type
and key params), one cluster per expanded subsystem, one edge per wire; a wire that closes a
loop is dashed and blue, and runs back against the flow through a point of its own just
before the input it feeds (see `_wire_lines`).
"""
from __future__ import annotations

import shutil
import subprocess

from .graph import FEEDBACK_COLOUR, BlockGraph, Flow, Node, Wire, children, flow_of


def _html(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def _q(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _dot_label(n: Node, flow: Flow) -> str:
    if n.kind in ("inport", "outport"):
        return _q(n.name)
    body = [f"<B>{_html(n.name)}</B>", f"<I>{_html(n.type)}</I>"] + [
        f'<FONT POINT-SIZE="8">{_html(p)}</FONT>' for p in n.params]
    colour = "#eef3fb" if n.kind == "subsystem" else "#ffffff"
    across = flow.rankdir == "LR"

    def ports(names: list[str], prefix: str, align: str) -> str:
        """The port cells: a column beside the body (left to right), a row above or below it."""
        if not names:
            return ""
        cells = [f'<TD PORT="{prefix}_{p}" ALIGN="{align}" BGCOLOR="#e8e8e8">'
                 f'<FONT POINT-SIZE="8">{_html(p)}</FONT></TD>' for p in names]
        rows = "".join(f"<TR>{c}</TR>" for c in cells) if across else f"<TR>{''.join(cells)}</TR>"
        cell = f'<TD CELLPADDING="0"><TABLE BORDER="0" CELLBORDER="0" CELLSPACING="1">{rows}</TABLE></TD>'
        return cell if across else f"<TR>{cell}</TR>"

    centre = f'<TD BGCOLOR="{colour}" CELLPADDING="4">{"<BR/>".join(body)}</TD>'
    inputs, outputs = ports(n.inputs, "i", "LEFT"), ports(n.outputs, "o", "RIGHT")
    rows = f"<TR>{inputs}{centre}{outputs}</TR>" if across else f"{inputs}<TR>{centre}</TR>{outputs}"
    return f'<<TABLE BORDER="1" CELLBORDER="0" CELLSPACING="0" CELLPADDING="0">{rows}</TABLE>>'


def _turn(w: Wire) -> str:
    """The id of the point where a feedback wire turns to enter its input as other wires do
    (from the left, or from above); never a block path, which has no colon."""
    return f"{w.dst}:{w.dst_port or 'in'}:feedback"


def _edge(tail: str, head: str, attrs: list[str]) -> str:
    return f"  {tail} -> {head}" + (f" [{', '.join(attrs)}]" if attrs else "") + ";"


def _wire_lines(w: Wire, flow: Flow) -> list[str]:
    """A wire from an output port to an input port, on the sides the flow gives. A feedback
    wire leaves its port sideways (downwards when the flow runs left to right) and runs
    back, outside the flow's order (``constraint=false``), to a point just before its input,
    which it then enters like any other wire: so the wires closing loops do not tangle at
    the inputs they feed. Both of its edges are dashed, in `FEEDBACK_COLOUR`."""
    label = [f"label={_q(w.label)}"] if w.label else []
    dst = _q(w.dst) + (f":{_q('i_' + w.dst_port)}:{flow.enter}" if w.dst_port else "")
    if not w.feedback:
        src = _q(w.src) + (f":{_q('o_' + w.src_port)}:{flow.leave}" if w.src_port else "")
        return [_edge(src, dst, label)]
    src = _q(w.src) + (f":{_q('o_' + w.src_port)}" if w.src_port else "") + f":{flow.back}"
    style = [f'color="{FEEDBACK_COLOUR}"', "style=dashed", 'class="feedback"']
    return [_edge(src, _q(_turn(w)), label + ["constraint=false", "arrowhead=none"] + style),
            _edge(_q(_turn(w)), dst, style)]


def to_dot(g: BlockGraph, flow: Flow | None = None) -> str:
    """Graphviz DOT text: one node per block, one edge per wire (two for a feedback wire, through
    the point where it turns), one cluster per expanded subsystem. The flow is left to right,
    or top to bottom when subsystems are expanded (unless given)."""
    flow = flow or flow_of(g)
    lines = [f"digraph {_q(g.name)} {{",
             f"  graph [rankdir={flow.rankdir}, fontname=Helvetica, fontsize=11, {flow.spacing}];",
             "  node [fontname=Helvetica, fontsize=10];",
             "  edge [fontname=Helvetica, fontsize=8, color=\"#555555\", arrowsize=0.6];"]
    inside = children(g)
    turns: dict[str, list[Wire]] = {}
    for w in g.wires:
        if w.feedback:
            dst = g.nodes[w.dst]   # the turn is drawn at the level the wire is written at
            level = g.clusters[dst.cluster].parent if dst.kind == "inport" else dst.cluster
            turns.setdefault(level, []).append(w)

    def emit(cluster: str, indent: str) -> None:
        for n in g.nodes.values():
            if n.cluster != cluster:
                continue
            if n.kind in ("inport", "outport"):
                shape = flow.interface[n.kind == "outport"]
                lines.append(f'{indent}{_q(n.id)} [label={_dot_label(n, flow)}, shape={shape}, style=filled, '
                             f'fillcolor="#fff4d6", fontsize=9];')
            else:
                lines.append(f"{indent}{_q(n.id)} [label={_dot_label(n, flow)}, shape=plain];")
        for w in turns.get(cluster, []):
            lines.append(f'{indent}{_q(_turn(w))} [shape=point, width=0.04, color="{FEEDBACK_COLOUR}"];')
        for cid in inside.get(cluster, []):
            lines.append(f"{indent}subgraph {_q('cluster_' + cid)} {{")
            lines.append(f'{indent}  label={_q(g.clusters[cid].label)}; style="rounded,filled"; '
                         f'fillcolor="#f7f9fc"; color="#8aa4cc";')
            emit(cid, indent + "  ")
            lines.append(f"{indent}}}")
    emit("", "  ")
    for w in g.wires:
        lines += _wire_lines(w, flow)
    lines.append("}")
    return "\n".join(lines) + "\n"


def run_dot(dot: str, fmt: str) -> bytes | None:
    """Render DOT text with Graphviz; None when the ``dot`` program is not available."""
    try:
        import graphviz
    except ImportError:
        graphviz = None
    if graphviz is not None:
        try:
            return graphviz.Source(dot).pipe(format=fmt)
        except graphviz.ExecutableNotFound:
            return None
    exe = shutil.which("dot")
    if exe is None:
        return None
    return subprocess.run([exe, f"-T{fmt}"], input=dot.encode(), capture_output=True, check=True).stdout
