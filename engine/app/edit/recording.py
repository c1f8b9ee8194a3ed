"""The edit operations of the ``record:`` list: add, remove and reorder the recorded signals.

``record`` is written either as a mapping ``column: signal`` (or ``column: {signal: s, unit: u}``)
or as a list of signals (each column is then named by the signal's text). Each op edits the
entry's own text and nothing else: an added entry is a line of its own in a block section (an
item in a flow one), a removed one takes its line with it, and a moved one is its lines (its
comment included) cut and put back before the entry it now precedes. Records are the top
level's (a run records what the top diagram's ``record`` names).
"""
from __future__ import annotations

from typing import Any

import yaml

from ...base import names
from ...format.diagram import Diagram
from . import yamltext as yt
from .columns import remove_metrics_of, remove_plot_columns
from .sections import next_top_key, section_text
from .values import reference
from .workspace import OpError, Workspace, near_hint

#: op name -> (required fields, optional fields)
RECORD_OPS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "record_add": (("signal",), ("as", "unit", "to")),
    "record_remove": (("column",), ()),
    "record_move": (("column", "to"), ()),
}


def _record(ws: Workspace) -> Any:
    """The top level's 'record' value node, or None."""
    found = yt.entry(ws.top.mapping_at(()), "record")
    if found is not None and not isinstance(found[1], (yaml.MappingNode, yaml.SequenceNode)):
        raise OpError("'record' is neither a mapping of columns nor a list of signals",
                      hint="write record: {column: signal, ...} or record: [signal, ...]")
    return found[1] if found else None


def _signal_node(item: Any) -> Any:
    if isinstance(item, yaml.MappingNode):
        found = yt.entry(item, "signal")
        return found[1] if found else None
    return item


def columns_of(rec: Any) -> list[tuple[str, Any, Any]]:
    """(column name, key node or None, value node) of each entry, in the file's order."""
    if rec is None:
        return []
    if isinstance(rec, yaml.MappingNode):
        return [(k.value, k, v) for k, v in rec.value]
    out = []
    for item in rec.value:
        sig = _signal_node(item)
        out.append((sig.value.strip() if isinstance(sig, yaml.ScalarNode) else "", None, item))
    return out


def _find(rec: Any, column: Any) -> int:
    cols = [c for c, _, _ in columns_of(rec)]
    if not isinstance(column, str) or column.strip() not in cols:
        raise OpError(f"no record column {column!r}",
                      hint=near_hint(str(column), cols, "record columns") if cols else "the diagram records nothing")
    return cols.index(column.strip())


def _position(to: Any, n: int, what: str) -> int:
    if isinstance(to, bool) or not isinstance(to, int) or not 0 <= to <= n:
        raise OpError(f"'{what}' must be a position from 0 to {n}, not {to!r}",
                      hint="0 is the first column (after 'time'); the positions count the columns as they are now")
    return to


def _entry_value_text(signal: str, unit: Any) -> str:
    if unit is None or unit == "":
        return yt.scalar_text(signal)
    if not isinstance(unit, str) or not unit.strip() or not unit.isprintable():
        raise OpError(f"'unit' must be a short text such as m, rad/s or -, not {unit!r}")
    return "{signal: " + yt.scalar_text(signal) + ", unit: " + yt.scalar_text(unit.strip()) + "}"


def record_add(ws: Workspace, diagram: Diagram, op: dict) -> None:
    """Record `signal` as column `as` (default: the signal's text) at position `to` (default: last)."""
    signal = reference(op["signal"], "'signal'")
    column = op.get("as", signal)
    problem = names.explain(names.COLUMN, column) if isinstance(column, str) else "is not a text"
    if problem or column == "time":
        raise OpError(f"record column name {column!r}: {problem or 'is the name of the time column'}",
                      hint="a column is named like x, z_d or u.out1")
    rec = _record(ws)
    present = columns_of(rec)
    if column in [c for c, _, _ in present]:
        raise OpError(f"the record already has a column '{column}'", hint="choose another name with 'as'")
    at = _position(op.get("to", len(present)), len(present), "to")
    value = _entry_value_text(signal, op.get("unit"))
    doc = ws.top
    mapping = doc.mapping_at(())
    if rec is None:
        key = yt.scalar_text(column)
        doc.text = yt.insert_entry(doc.text, mapping, "record", section_text(doc.text, mapping, (key,), value, False),
                                   before=next_top_key(mapping, "record"))
        return
    if isinstance(rec, yaml.SequenceNode):
        if column != signal:
            raise OpError(f"the record is a list of signals, so its columns are named by them: "
                          f"'{signal}' cannot be recorded as '{column}'",
                          hint="leave out 'as', or write the record as a mapping column: signal")
        doc.text = yt.insert_item(doc.text, rec, at, value)
        return
    before = present[at][0] if at < len(present) else None
    doc.text = yt.insert_entry(doc.text, rec, yt.scalar_text(column), value, before=before)


def record_remove(ws: Workspace, diagram: Diagram, op: dict) -> None:
    """Stop recording a column; what 'plots' draws of it and the metrics that read it go too."""
    rec = _record(ws)
    i = _find(rec, op["column"])
    column = columns_of(rec)[i][0]
    doc = ws.top
    if len(rec.value) == 1:
        doc.text = yt.remove_entry(doc.text, doc.mapping_at(()), "record")
    elif isinstance(rec, yaml.SequenceNode):
        doc.text = yt.remove_item(doc.text, rec, i)
    else:
        doc.text = yt.remove_entry(doc.text, rec, column)
    top = lambda: doc.mapping_at(())  # noqa: E731
    remove_plot_columns(doc, top, [column])
    remove_metrics_of(doc, top, [column])


def record_move(ws: Workspace, diagram: Diagram, op: dict) -> None:
    """Move a column to position `to` of the record (0 first), its text (and comment) with it."""
    rec = _record(ws)
    i = _find(rec, op["column"])
    n = len(rec.value)
    to = _position(op["to"], n - 1, "to")
    if to == i:
        return
    doc = ws.top
    text = doc.text
    spans = [_entry_span(text, rec, j) for j in range(n)]
    a, b = spans[i]
    moved = text[a:b]
    if rec.flow_style:
        order = list(range(n))
        order.insert(to, order.pop(i))
        items = [text[s:e] for s, e in spans]
        doc.text = yt.splice(text, spans[0][0], spans[-1][1], ", ".join(items[j] for j in order))
        return
    nl = yt.newline_of(text)
    if not moved.endswith("\n"):  # the file's last line, with no line end: the line before it now is
        moved += nl
        a -= len(nl)
    rest = yt.splice(text, a, b, "")
    after = to + (1 if to > i else 0)   # the entry it goes before, counted in the record as it was
    target = spans[after][0] if after < n else spans[-1][1]
    if target > a:
        target -= b - a
    if target == len(rest) and not rest.endswith("\n"):
        moved = nl + moved[:-len(nl)]
    doc.text = yt.splice(rest, target, target, moved)


def _entry_span(text: str, rec: Any, j: int) -> tuple[int, int]:
    """The text of entry `j`: in a flow collection the entry itself; in a block one its whole
    lines (from the key or dash to the end of the line its value ends on, the comment included)."""
    if isinstance(rec, yaml.MappingNode):
        first, last = rec.value[j]
    else:
        first = last = rec.value[j]
    if rec.flow_style:
        return yt.start(first), yt.end(text, last)
    begin = yt.start(first) if isinstance(rec, yaml.MappingNode) else text.rfind("-", 0, yt.start(first))
    return yt.line_start(text, begin), yt.next_line(text, yt.end(text, last))


HANDLERS = {"record_add": record_add, "record_remove": record_remove, "record_move": record_move}
