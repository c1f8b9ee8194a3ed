"""Units of a flat diagram's signals, resolved at compile, and the wires whose units disagree.

An output's unit is the one its port declares; an output without one takes the unit of the
inputs named by its block's `unit_from_inputs` when they all carry the same known unit (a
Demux of a position in m gives three signals in m); otherwise it is unknown (""). An input
port may declare the unit it expects: a wire bringing another known unit is reported as a
located `DiagramWarning` (the run goes on: units are labels, blockrun converts nothing).
"""
from __future__ import annotations

from typing import Sequence

from ..base.errors import DiagramWarning
from ..base.units import ALL_INPUTS
from .elaborate import Endpoint, FlatBlock


def resolve_units(blocks: Sequence[FlatBlock], order: Sequence[int]) -> dict[Endpoint, str]:
    """Every output endpoint's unit ("" unknown), visiting the blocks in topological `order`."""
    units: dict[Endpoint, str] = {(fb.path, pt.name): "" for fb in blocks for pt in fb.block.output_ports()}
    for _ in range(4):  # a unit entering through a feedback loop needs another pass; loops are short
        changed = False
        for i in order:
            fb = blocks[i]
            blk = fb.block
            wanted = blk.unit_from_inputs
            ports = [pt.name for pt in blk.input_ports()]
            sources = [ep for port, ep in zip(ports, fb.inputs) if ALL_INPUTS in wanted or port in wanted]
            found = {units[ep] for ep in sources}
            passed = found.pop() if len(found) == 1 else ""
            for pt in blk.output_ports():
                unit = pt.unit or passed
                key = (fb.path, pt.name)
                if unit and units[key] != unit:
                    units[key] = unit
                    changed = True
        if not changed:
            break
    return units


def unit_warnings(blocks: Sequence[FlatBlock], units: dict[Endpoint, str]) -> list[DiagramWarning]:
    """A warning for every wire that brings a known unit into an input declaring another one."""
    found = []
    for fb in blocks:
        for i, (port, ep) in enumerate(zip(fb.block.input_ports(), fb.inputs)):
            brought = units.get(ep, "")
            if port.unit and brought and not same_unit(brought, port.unit):
                found.append(DiagramWarning(
                    f"unit mismatch: '{ep[0]}.{ep[1]}' is in {brought}, but input '{port.name}' of "
                    f"{fb.spec.type} '{fb.path}' expects {port.unit}", fb.input_locs[i],
                    hint=f"connect a signal in {port.unit}, or convert this one (a Gain; deg() and rpm() "
                         f"give radians); blockrun uses the values as they are"))
    return found


def same_unit(a: str, b: str) -> bool:
    """Whether two unit labels name the same unit (spaces aside: 'N*m' and 'N * m')."""
    return a.replace(" ", "") == b.replace(" ", "")
