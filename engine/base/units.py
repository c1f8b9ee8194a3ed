"""Units of signals and recorded columns.

A block output's unit is the one its port declares (``Port(..., unit="m")``); an output
without one takes the unit of the inputs named by the block's `unit_from_inputs` when they
all have the same known unit (so ``Demux`` of a position in m gives three columns in m);
otherwise it is unknown (""). A diagram's ``record`` entry may state a column's unit
(``z: {signal: pos.out3, unit: m}``), which wins. Units are labels for people and tools
(run.json, Parquet metadata, plot axes); blockrun does not convert or check them.
"""
from __future__ import annotations

from typing import Any

ALL_INPUTS = "*"
UNIT_CHARS = 40


def signal_units(nodes: Any, signals: Any) -> dict[int, str]:
    """Signal id -> unit ("" unknown), for nodes in topological order."""
    units = {s.id: "" for s in signals}
    for _ in range(4):  # a unit entering through a feedback loop needs another pass; loops are short
        changed = False
        for nd in nodes:
            blk = nd.block
            declared = {pt.name: pt.unit for pt in blk.output_ports()}
            wanted = blk.unit_from_inputs
            if ALL_INPUTS in wanted:
                sources = list(nd.ins)
            else:
                sources = [sid for port, sid in zip(nd.in_ports, nd.ins) if port in wanted]
            found = {units[sid] for sid in sources}
            passed = found.pop() if len(found) == 1 else ""
            for port, sid in zip(nd.out_ports, nd.outs):
                unit = declared.get(port) or passed
                if unit and units[sid] != unit:
                    units[sid] = unit
                    changed = True
        if not changed:
            break
    return units


def record_units(plan: Any) -> dict[str, str]:
    """Recorded column -> unit: the diagram's stated unit, else the signal's ("" unknown)."""
    stated = getattr(plan.diagram, "record_units", {}) or {}
    by_signal = signal_units(plan.nodes, plan.signals)
    return {col: stated.get(col) or by_signal.get(sid, "") for col, sid in plan.record}


def header_units(header: list[str], units: dict[str, str]) -> dict[str, str]:
    """Unit of every header column: 'time' is in s, 'col[i]' has the unit of 'col'."""
    out = {}
    for name in header:
        base = name.split("[", 1)[0]
        out[name] = "s" if name == "time" else units.get(base, "")
    return out
