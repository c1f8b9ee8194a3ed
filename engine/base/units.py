"""Units of signals and recorded columns.

A block output's unit is the one its port declares (``Port(..., unit="m")``); an output
without one takes the unit of the inputs named by the block's `unit_from_inputs` when they
all have the same known unit (so ``Demux`` of a position in m gives three columns in m);
otherwise it is unknown (""). A diagram's ``record`` entry may state a column's unit
(``z: {signal: pos.out3, unit: m}``), which wins. An input port may declare the unit it
expects. Compile resolves every signal's unit (`blockrun.engine.plan.units`): the plan's
signals carry them and ``plan.record_units`` has every recorded column's, and a wire that
brings a known unit into an input expecting another is a located warning. Units are labels
for people and tools (run.json, Parquet metadata, plot axes): blockrun converts nothing.
"""
from __future__ import annotations

ALL_INPUTS = "*"
UNIT_CHARS = 40


def header_units(header: list[str], units: dict[str, str]) -> dict[str, str]:
    """Unit of every header column: 'time' is in s, 'col[i]' has the unit of 'col'."""
    out = {}
    for name in header:
        base = name.split("[", 1)[0]
        out[name] = "s" if name == "time" else units.get(base, "")
    return out
