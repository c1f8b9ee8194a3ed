"""Renaming a block, with every reference to it (deleting one: deletion.py).

A reference to block B of level L is written at L (``B``, ``B.port``) or at a level above
it through the subsystem names between them (``sub.B`` for an Outport B, ``sub.B.port``):
in ``inputs``, in ``record`` and, where ``record`` is a list (its columns are then the
signals' names), in ``plots``. A subsystem's inputs written as a mapping name its Inports.
A subsystem file used by several subsystem blocks of the diagram is one level written once:
a rename or a delete inside it follows the references above each of them. A rename (and a
delete) also looks at the other diagrams in the folder tree that use the file (users.py): those
that refer to the block are refused, followed too or left, as the op's 'others' says.
"""
from __future__ import annotations

from typing import Any, Iterator

import yaml

from ...base import names
from ...format.diagram import WHY_BLOCK
from . import yamltext as yt
from .users import other_users, twins
from .workspace import Level, OpError, Workspace

Span = yt.Span


def _levels_up(lvl: Level) -> Iterator[tuple[Level, tuple[str, ...]]]:
    """Each level from `lvl` up to the top, with the subsystem names from it down to `lvl`."""
    at: Level | None = lvl
    while at is not None:
        yield at, lvl.chain[len(at.chain):]
        at = at.parent


def _scalars(node: Any) -> list[Any]:
    if isinstance(node, yaml.ScalarNode):
        return [node]
    if isinstance(node, yaml.SequenceNode):
        return [n for n in node.value if isinstance(n, yaml.ScalarNode)]
    if isinstance(node, yaml.MappingNode):
        return [v for _, v in node.value if isinstance(v, yaml.ScalarNode)]
    return []


def _record_nodes(mapping: Any) -> tuple[Any, list[Any]]:
    """The 'record' value node and (entry index, scalar node of its signal) of each entry."""
    found = yt.entry(mapping, "record")
    if found is None:
        return None, []
    rec = found[1]
    items = rec.value if isinstance(rec, yaml.SequenceNode) else [v for _, v in rec.value] \
        if isinstance(rec, yaml.MappingNode) else []
    out = []
    for i, item in enumerate(items):
        if isinstance(item, yaml.MappingNode):
            sig = yt.entry(item, "signal")
            if sig is not None and isinstance(sig[1], yaml.ScalarNode):
                out.append((i, sig[1]))
        elif isinstance(item, yaml.ScalarNode):
            out.append((i, item))
    return rec, out


def _input_nodes(mapping: Any) -> list[Any]:
    blocks = yt.entry(mapping, "blocks")
    out = []
    for _, bnode in (blocks[1].value if blocks and isinstance(blocks[1], yaml.MappingNode) else []):
        if isinstance(bnode, yaml.MappingNode):
            found = yt.entry(bnode, "inputs")
            if found is not None:
                out += _scalars(found[1])
    return out


def _plot_nodes(mapping: Any) -> list[Any]:
    plots = yt.entry(mapping, "plots")
    out = []
    for _, fig in (plots[1].value if plots and isinstance(plots[1], yaml.MappingNode) else []):
        if not isinstance(fig, yaml.MappingNode):
            continue
        for key, value in fig.value:
            if key.value in ("x", "y", "z"):
                out += _scalars(value)
            elif key.value == "panels" and isinstance(value, yaml.SequenceNode):
                for panel in value.value:
                    if isinstance(panel, yaml.MappingNode):
                        for pk, pv in panel.value:
                            if pk.value in ("signals", "commanded"):
                                out += _scalars(pv)
    return out


def _points_at(ref: str, prefix: tuple[str, ...], name: str) -> bool:
    parts = ref.strip().split(".")
    return len(parts) > len(prefix) and tuple(parts[:len(prefix)]) == prefix and parts[len(prefix)] == name


def _renamed(ref: str, prefix: tuple[str, ...], new: str) -> str:
    parts = ref.strip().split(".")
    parts[len(prefix)] = new
    return ".".join(parts)


def _check_new_name(lvl: Level, new: Any) -> str:
    if not isinstance(new, str):
        raise OpError(f"'new' must be a block name, not {new!r}")
    problem = names.explain(names.IDENTIFIER, new)
    if problem:
        raise OpError(f"block name {new!r}: {problem}", hint=WHY_BLOCK)
    if new in lvl.diagram.blocks:
        raise OpError(f"a block '{new}' already exists{lvl.where()}", hint="choose another name")
    return new


#: What a rename or a delete does to the other diagrams that use the block's file ('others').
OTHERS = ("refuse", "update", "leave")


class _Spans:
    """The edits of a rename, by document (each document once, whichever workspace reached it)."""

    def __init__(self, old: str, new: str) -> None:
        self.old, self.new = old, new
        self.by_doc: dict[int, tuple[Any, list[Span]]] = {}

    def put(self, doc: Any, span: Span) -> None:
        edits = self.by_doc.setdefault(id(doc), (doc, []))[1]
        if span not in edits:
            edits.append(span)

    def rekey(self, doc: Any, mapping: Any, section: str) -> None:
        found = yt.entry(mapping, section)
        key = yt.entry(found[1], self.old) if found and isinstance(found[1], yaml.MappingNode) else None
        if key is not None:
            self.put(doc, yt.renamed_key(doc.text, key[0], self.new))

    def follow(self, levels: list[Level]) -> None:
        for twin in levels:
            _follow_up(twin, self.old, self.new, self.put, self.rekey)

    def beyond(self, other: "_Spans") -> "_Spans":
        """The edits of `self` that `other` does not make."""
        out = _Spans(self.old, self.new)
        for doc, edits in self.by_doc.values():
            mine = other.by_doc.get(id(doc), (doc, []))[1]
            for span in edits:
                if span not in mine:
                    out.put(doc, span)
        return out


def rename_block(ws: Workspace, lvl: Level, old: str, new: Any, others: Any = "refuse") -> None:
    """Rename block `old` of level `lvl` and every reference to it, at every level above each
    subsystem block of the diagram that uses the level's file. Other diagrams in the folder tree
    that use the file and refer to the block (users.py) are, by `others`: 'refuse' (the default)
    named in the refusal, nothing changed; 'update' renamed there too (saved with the rest);
    'leave' left as they are, named in a note (they no longer validate)."""
    lvl.block(old)
    new = _check_new_name(lvl, new)
    if others not in OTHERS:
        raise OpError(f"'others' must be one of {', '.join(OTHERS)}, not {others!r}",
                      hint="what to do with other diagrams that use this file and refer to the block")
    spans = _Spans(old, new)
    spans.rekey(lvl.doc, lvl.mapping(), "blocks")
    spans.rekey(lvl.doc, lvl.mapping(), "layout")
    spans.follow(twins(ws, lvl))   # the same file used by other subsystem blocks: their parents follow too
    if lvl.doc is not ws.top:   # a subsystem file: other diagrams may use it too
        _other_diagrams(ws, lvl, spans, others)
    for doc, edits in spans.by_doc.values():
        doc.text = yt.splice_all(doc.text, edits)


def _other_diagrams(ws: Workspace, lvl: Level, spans: _Spans, others: str) -> None:
    """The references to the renamed block in other diagrams that use its file, as `others` says."""
    broken: list[tuple[Workspace, _Spans]] = []
    for other, levels in other_users(ws, lvl):
        theirs = _Spans(spans.old, spans.new)
        theirs.follow(levels)
        extra = theirs.beyond(spans)
        if extra.by_doc:
            broken.append((other, extra))
    if not broken:
        return
    tops = ", ".join(other.shown for other, _ in broken)
    files = sorted({doc.shown for _, extra in broken for doc, _ in extra.by_doc.values()})
    what = f"'{lvl.path}/{spans.old}'" if lvl.chain else f"'{spans.old}'"
    if others == "refuse":
        raise OpError(f"{what} is written in {lvl.doc.shown}, which other diagrams use too ({tops}): "
                      f"renaming it would break their references to it in {', '.join(files)}",
                      hint='add "others": "update" to rename it there too (saved with this file), or '
                           '"others": "leave" to leave them as they are (they will not validate)')
    if others == "update":
        for other, extra in broken:
            ws.docs.update({key: doc for key, doc in other.docs.items() if key not in ws.docs})
            for doc, edits in extra.by_doc.values():
                for span in edits:
                    spans.put(doc, span)
        ws.notes.append(f"renamed {what} in the other diagrams that use {lvl.doc.shown} too: {', '.join(files)}")
        return
    ws.notes.append(f"left as they are, referring to {what} by its old name: {', '.join(files)} "
                    f"(used by {tops}; they will not validate until fixed)")


def _follow_up(lvl: Level, old: str, new: str, put: Any, rekey: Any) -> None:
    """The references to block `old` of level `lvl` renamed at that level and every level above."""
    for at, prefix in _levels_up(lvl):
        mapping, doc = at.mapping(), at.doc
        rec, indexed = _record_nodes(mapping)
        rec_signals = [node for _, node in indexed]
        columns: dict[str, str] = {}
        for node in _input_nodes(mapping) + rec_signals:
            if _points_at(node.value, prefix, old):
                renamed = _renamed(node.value, prefix, new)
                put(doc, (yt.start(node), yt.end(doc.text, node), yt.scalar_text(renamed, node.style or "")))
                if isinstance(rec, yaml.SequenceNode) and node in rec_signals:
                    columns[node.value.strip()] = renamed
        for node in _plot_nodes(mapping) if columns else []:
            base, bracket, rest = node.value.strip().partition("[")
            if base in columns:
                put(doc, (yt.start(node), yt.end(doc.text, node),
                          yt.scalar_text(columns[base] + bracket + rest, node.style or "")))
        if at is lvl.parent:  # the subsystem block's inputs written as a mapping name its Inports
            sub = yt.entry(yt.entry(mapping, "blocks")[1], lvl.chain[-1])[1]
            found = yt.entry(sub, "inputs") if isinstance(sub, yaml.MappingNode) else None
            if found is not None and isinstance(found[1], yaml.MappingNode):
                rekey(doc, sub, "inputs")
