"""A diagram's picture as a Mermaid flowchart (`to_mermaid`), for Markdown renderers that know Mermaid.

The same content as the DOT picture (engine/output/dot.py): a node per block, a subgraph per
expanded subsystem, a labelled link per wire; a wire that closes a loop is a dotted link,
in the feedback colour (``linkStyle``).
"""
from __future__ import annotations

from .graph import FEEDBACK_COLOUR, BlockGraph, children, flow_of


def _mid(path: str) -> str:
    """A Mermaid node id: never a keyword (the 'n_' prefix), dots as '__'."""
    return "n_" + path.replace(".", "__")


def _mtext(text: str) -> str:
    return text.replace("&", "#amp;").replace('"', "#quot;").replace("<", "#lt;").replace(">", "#gt;")


def to_mermaid(g: BlockGraph) -> str:
    """A Mermaid flowchart (for Markdown): nodes, subgraphs for expanded subsystems, labelled wires
    (a feedback wire dotted, ``-.->``, and coloured by a ``linkStyle``); left to right, or top
    to bottom when subsystems are expanded (as `to_dot`)."""
    lines = [f"flowchart {flow_of(g).rankdir}"]
    inside = children(g)

    def emit(cluster: str, indent: str) -> None:
        for n in g.nodes.values():
            if n.cluster != cluster:
                continue
            if n.kind in ("inport", "outport"):
                lines.append(f'{indent}{_mid(n.id)}(["{_mtext(n.name)}"])')
            else:
                text = "<br/>".join([f"<b>{_mtext(n.name)}</b>", f"<i>{_mtext(n.type)}</i>"]
                                    + [_mtext(p) for p in n.params])
                open_, close = ("[[", "]]") if n.kind == "subsystem" else ("[", "]")
                lines.append(f'{indent}{_mid(n.id)}{open_}"{text}"{close}')
        for cid in inside.get(cluster, []):
            lines.append(f'{indent}subgraph c_{cid.replace(".", "__")}["{_mtext(g.clusters[cid].label)}"]')
            emit(cid, indent + "  ")
            lines.append(f"{indent}end")
    emit("", "  ")
    feedback = []
    for i, w in enumerate(g.wires):  # link i of the chart is wire i: no link is written before these
        text = w.text()
        label = f'|"{_mtext(text)}"|' if text else ""
        lines.append(f"  {_mid(w.src)} {'-.->' if w.feedback else '-->'}{label} {_mid(w.dst)}")
        if w.feedback:
            feedback.append(str(i))
    if feedback:
        lines.append(f"  linkStyle {','.join(feedback)} stroke:{FEEDBACK_COLOUR}")
    return "\n".join(lines) + "\n"
