"""A diagram's picture as a file: the format a file name asks for, and the picture in it.

SVG and PNG are rendered from the DOT text by Graphviz's ``dot`` (engine/output/dot.py);
without ``dot`` the DOT text is given instead. Mermaid is text (engine/output/mermaid.py).
"""
from __future__ import annotations

from pathlib import Path

from .dot import run_dot, to_dot
from .graph import BlockGraph
from .mermaid import to_mermaid

#: What `render` makes (``blockrun graph --format``).
FORMATS = ("svg", "png", "dot", "mermaid")


def format_for(path: str | Path, given: str | None) -> str:
    """The picture format: as given, else from the file's suffix (default svg)."""
    if given:
        return given
    suffix = Path(path).suffix.lower()
    return {".png": "png", ".dot": "dot", ".gv": "dot", ".mmd": "mermaid", ".mermaid": "mermaid",
            ".md": "mermaid"}.get(suffix, "svg")


def render(g: BlockGraph, fmt: str) -> tuple[bytes | str, str]:
    """The picture as bytes (svg, png) or text (dot, mermaid), and the format actually produced
    ('dot' when svg/png was asked for but Graphviz's ``dot`` is not installed)."""
    if fmt == "mermaid":
        return to_mermaid(g), "mermaid"
    dot = to_dot(g)
    if fmt == "dot":
        return dot, "dot"
    data = run_dot(dot, fmt)
    return (dot, "dot") if data is None else (data, fmt)
