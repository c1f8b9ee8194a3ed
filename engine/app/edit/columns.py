"""Taking a recorded signal out of a diagram level: its 'record' entry and what 'plots' draws of it.

When a block is deleted, the record columns of its signals go, and with them their traces in
the plots: a time panel's trace (and its commanded trace) is dropped, a panel left with no
trace goes, a figure left with no panel goes, an xy or xyz figure of the column goes; a
panel's 'commanded' list goes whole when it names the column (it pairs with every trace); a
metric whose expression reads the column goes. Each
removal is made on freshly composed nodes (the diagram need not load in between).
"""
from __future__ import annotations

from typing import Any, Callable

import yaml

from . import yamltext as yt
from .document import Document


def _column_of(text: str) -> str:
    """'x[2]' -> 'x' (a plot may draw one element of a vector column)."""
    return text.strip().partition("[")[0]


def remove_record_entries(doc: Document, mapping: Callable[[], Any], refers: Callable[[str], bool]) -> list[str]:
    """Remove each 'record' entry whose signal `refers(signal)`; return the removed column names."""
    removed = []
    while True:
        found = yt.entry(mapping(), "record")
        if found is None:
            return removed
        rec = found[1]
        items = (list(enumerate(rec.value)) if isinstance(rec, yaml.SequenceNode) else
                 [(i, v) for i, (_, v) in enumerate(rec.value)] if isinstance(rec, yaml.MappingNode) else [])
        for i, item in items:
            signal = yt.entry(item, "signal") if isinstance(item, yaml.MappingNode) else (None, item)
            node = signal[1] if signal else None
            if isinstance(node, yaml.ScalarNode) and refers(node.value):
                if isinstance(rec, yaml.SequenceNode):
                    removed.append(node.value.strip())
                    doc.text = _remove_or_empty(doc, mapping, "record", rec, lambda: yt.remove_item(doc.text, rec, i))
                else:
                    removed.append(rec.value[i][0].value)
                    doc.text = _remove_or_empty(doc, mapping, "record", rec,
                                                lambda: yt.remove_entry(doc.text, rec, rec.value[i][0].value))
                break
        else:
            return removed


def _remove_or_empty(doc: Document, parent: Callable[[], Any], key: str, node: Any, remove: Callable[[], str]) -> str:
    """`remove()`, or the whole entry `key` of `parent()` when `node` would be left empty."""
    if len(node.value) == 1:
        return yt.remove_entry(doc.text, parent(), key)
    return remove()


def remove_plot_columns(doc: Document, mapping: Callable[[], Any], columns: list[str]) -> None:
    """Drop from 'plots' every trace, panel or figure that draws one of `columns`."""
    gone = set(columns)
    while gone and _remove_one(doc, mapping, gone):
        pass


def _plots(mapping: Callable[[], Any]) -> Any:
    found = yt.entry(mapping(), "plots")
    return found[1] if found and isinstance(found[1], yaml.MappingNode) else None


def _remove_one(doc: Document, mapping: Callable[[], Any], gone: set[str]) -> bool:
    plots = _plots(mapping)
    if plots is None:
        return False
    for fkey, fig in plots.value:
        if not isinstance(fig, yaml.MappingNode):
            continue
        drop_figure = lambda: _remove_or_empty(doc, mapping, "plots", plots,  # noqa: E731
                                               lambda: yt.remove_entry(doc.text, plots, fkey.value))
        for key, value in fig.value:
            if key.value in ("x", "y", "z") and isinstance(value, yaml.ScalarNode) and _column_of(value.value) in gone:
                doc.text = drop_figure()
                return True
        panels = yt.entry(fig, "panels")
        if panels is None or not isinstance(panels[1], yaml.SequenceNode):
            continue
        for p, panel in enumerate(panels[1].value):
            if not isinstance(panel, yaml.MappingNode):
                continue
            commanded = yt.entry(panel, "commanded")
            if commanded is not None and any(isinstance(c, yaml.ScalarNode) and _column_of(c.value) in gone
                                             for c in _items(commanded[1])):
                doc.text = yt.remove_entry(doc.text, panel, "commanded")  # set points pair with every trace
                return True
            signals = yt.entry(panel, "signals")
            if signals is None:
                continue
            traces = _items(signals[1])
            hit = next((i for i, t in enumerate(traces)
                        if isinstance(t, yaml.ScalarNode) and _column_of(t.value) in gone), None)
            if hit is None:
                continue
            if len(traces) == 1:  # the panel goes (the figure too, if it was its only panel)
                if len(panels[1].value) == 1:
                    doc.text = drop_figure()
                else:
                    doc.text = yt.remove_item(doc.text, panels[1], p)
                return True
            if commanded is not None and isinstance(commanded[1], yaml.SequenceNode) \
                    and len(commanded[1].value) == len(traces):
                doc.text = yt.remove_item(doc.text, commanded[1], hit)  # the later of the two spans first
                signals = yt.entry(_fresh_panel(mapping, fkey.value, p), "signals")
            doc.text = yt.remove_item(doc.text, signals[1], hit)
            return True
    return False


def _items(node: Any) -> list[Any]:
    return node.value if isinstance(node, yaml.SequenceNode) else [node]


def _fresh_panel(mapping: Callable[[], Any], figure: str, p: int) -> Any:
    fig = yt.entry(_plots(mapping), figure)[1]
    return yt.entry(fig, "panels")[1].value[p]


def remove_metrics_of(doc: Document, mapping: Callable[[], Any], columns: list[str]) -> None:
    """Drop each 'metrics' entry whose expression names one of `columns` (the whole section when
    none is left)."""
    from ...base.expr import ExprError, parse
    gone = set(columns)
    while gone:
        found = yt.entry(mapping(), "metrics")
        if found is None or not isinstance(found[1], yaml.MappingNode):
            return
        for key, value in found[1].value:
            try:
                used = parse(value.value).names if isinstance(value, yaml.ScalarNode) else set()
            except ExprError:  # the validation of the result reports it
                used = set()
            if used & gone:
                doc.text = _remove_or_empty(doc, mapping, "metrics", found[1],
                                            lambda: yt.remove_entry(doc.text, found[1], key.value))
                break
        else:
            return
