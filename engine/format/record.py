"""The ``record:`` section of a diagram: the signals a run records, by column name.

    record:                    # column: signal (the CSV column's name, then what it records)
      z: plant.position
      thrust: {signal: mixer.out, unit: N}     # with a unit for the column
    record: [x, v]             # or a list of signals, each named as written

``time`` is the name of the time column and no recorded column's.
"""
from __future__ import annotations

from typing import Any

from ..base import names
from ..base.errors import DiagramError, Location
from ..base.units import UNIT_CHARS
from .checks import expect_mapping
from .refs import Ref, parse_ref
from .yamlio import LocDict, LocList

WHY_COLUMN = "column names are written into CSV headers that spreadsheets open"
RECORD_ENTRY_KEYS = ("signal", "unit")


def record_entry(value: Any, loc: Location, what: str) -> tuple[Ref, str]:
    """A record entry: a signal reference, or ``{signal: ref, unit: text}``."""
    if not isinstance(value, LocDict):
        return parse_ref(value, loc, what), ""
    for key in value:
        if key not in RECORD_ENTRY_KEYS:
            raise DiagramError(f"{what}: unknown key {key!r}", value.key_loc(key),
                               hint="a record entry is a signal, or {signal: <signal>, unit: <unit>}")
    if "signal" not in value:
        raise DiagramError(f"{what} has no 'signal'", value.loc, hint="write {signal: <signal>, unit: <unit>}")
    unit = value.get("unit", "")
    if not isinstance(unit, str) or len(unit) > UNIT_CHARS or not unit.isprintable():
        raise DiagramError(f"{what}: 'unit' must be a short text such as m, rad/s or -, not {unit!r}",
                           value.loc_of("unit"))
    return parse_ref(value["signal"], value.loc_of("signal"), what), unit.strip()


def parse_record(rec: Any, loc: Location) -> tuple[list[tuple[str, Ref]], dict[str, str]]:
    """The checked ``record:`` section `rec` (at `loc`): its (column, reference) pairs in order,
    and the units its entries state, by column."""
    record: list[tuple[str, Ref]] = []
    record_units: dict[str, str] = {}
    if rec is None:
        return record, record_units
    if isinstance(rec, LocList):
        for i, item in enumerate(rec):
            r, unit = record_entry(item, rec.loc_of(i), "a 'record' entry")
            if r.text == "time":
                raise DiagramError("'time' is the name of the time column; record this signal "
                                   "under another name ('record: {t: time}')", r.loc)
            record.append((r.text, r))
            if unit:
                record_units[r.text] = unit
    else:
        rec = expect_mapping(rec, loc, "'record'",
                             hint="write 'column: signal' pairs, or a list of signals")
        for col, item in rec.items():
            names.check(names.COLUMN, col, rec.key_loc(col), "record column name", WHY_COLUMN,
                        fallback="column")
            if col == "time":
                raise DiagramError("'time' is the name of the time column; choose another column name",
                                   rec.key_loc(col))
            r, unit = record_entry(item, rec.loc_of(col), f"record column '{col}'")
            record.append((col, r))
            if unit:
                record_units[col] = unit
    seen: dict[str, Location] = {}
    for col, r in record:
        if col in seen:
            raise DiagramError(f"record column '{col}' appears twice", r.loc)
        seen[col] = r.loc
    return record, record_units
