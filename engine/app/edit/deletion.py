"""Deleting a block, with every reference to it.

The wires the block feeds are disconnected (the inputs it fed are then unconnected, as in
Simulink, until connected again); the 'record' entries of its signals, what 'plots' draws of
them and the 'metrics' that read them (columns.py) and its 'layout' entry go too; so does the
wire into a deleted Inport of a subsystem. In a subsystem file used by several subsystem blocks
this is done above each of them. Inside a subsystem file, the other diagrams of the folder tree
that use the file and refer to the block (users.py) are, as the op's 'others' says, refused
(the default), followed (the same removals made there, saved with the rest) or left as they are.
"""
from __future__ import annotations

import yaml

from . import yamltext as yt
from .columns import remove_metrics_of, remove_plot_columns, remove_record_entries
from .connections import disconnect_text
from .ports import spec_ports
from .references import OTHERS, _levels_up, _points_at
from .users import other_users, twins
from .workspace import OpError, Workspace


def delete_block(ws: Workspace, chain: tuple[str, ...], name: str, others: object = "refuse") -> None:
    """Delete block `name` of level `chain` and every reference to it (see the module's text);
    `others` ('refuse', 'update' or 'leave') says what happens to other diagrams that use the
    block's subsystem file and refer to it."""
    lvl = ws.level(chain)
    lvl.block(name)
    if others not in OTHERS:
        raise OpError(f"'others' must be one of {', '.join(OTHERS)}, not {others!r}",
                      hint="what to do with other diagrams that use this file and refer to the block")
    users = other_users(ws, lvl) if lvl.doc is not ws.top else []   # found while they all still load
    _follow(ws, [twin.chain for twin in twins(ws, lvl)], name)
    if users:
        _other_diagrams(ws, "/".join(chain + (name,)), lvl.doc.shown, name, users, str(others))
    lvl = ws.level(chain)
    mapping = lvl.mapping()
    for section in ("layout", "blocks"):
        found = yt.entry(mapping, section)
        if found is not None and isinstance(found[1], yaml.MappingNode) and yt.entry(found[1], name):
            if section == "layout" and len(found[1].value) == 1:
                lvl.doc.text = yt.remove_entry(lvl.doc.text, mapping, "layout")
            else:
                lvl.doc.text = yt.remove_entry(lvl.doc.text, found[1], name)
            mapping = lvl.mapping()


def _follow(ws: Workspace, chains: list[tuple[str, ...]], name: str) -> list[str]:
    """Remove the references to block `name` of each level in `chains` (the block itself stays):
    its wires, its record columns with their plots and metrics. Returns the inputs left unconnected."""
    unwired = []
    for each in chains:
        while (hit := _disconnect_one(ws, each, name)) is not None:
            if hit[1]:
                unwired.append(hit[0])
    for each in chains:
        for at, prefix in _levels_up(ws.level(each)):
            removed = remove_record_entries(at.doc, at.mapping, lambda ref: _points_at(ref, prefix, name))
            remove_plot_columns(at.doc, at.mapping, removed)
            remove_metrics_of(at.doc, at.mapping, removed)
    return unwired


def _other_diagrams(ws: Workspace, what: str, file: str, name: str,
                    users: list[tuple[Workspace, list]], others: str) -> None:
    """The references to the deleted block in other diagrams that use its file, as `others` says.
    Each other diagram gets the removals `_follow` makes (after this diagram's, so a file both
    reach is edited once); what they change there is what refers to the block."""
    hits: list[tuple[Workspace, list, list[str]]] = []
    for other, levels in users:
        other.docs.update(ws.docs)   # the texts as edited so far (by this diagram, an earlier 'update')
        other.top = other.docs[str(other.path.resolve())]
        before = other.texts()
        unwired = _follow(other, [level.chain for level in levels], name)
        changed = [(key, doc) for key, doc in other.docs.items() if doc.text != before.get(key, doc.original)]
        if not changed:
            continue
        hits.append((other, [doc for _, doc in changed], unwired))
        if others == "update":
            ws.docs.update({key: doc for key, doc in other.docs.items() if key not in ws.docs})
        else:
            for key, doc in changed:
                doc.text = before.get(key, doc.original)
    if not hits:
        return
    tops = ", ".join(other.shown for other, _, _ in hits)
    files = ", ".join(sorted({doc.shown for _, docs, _ in hits for doc in docs}))
    shown = f"'{what}'"
    if others == "refuse":
        raise OpError(f"{shown} is written in {file}, which other diagrams use too ({tops}): "
                      f"deleting it would break their references to it in {files}",
                      hint='add "others": "update" to delete their references too (their record columns '
                           'of it removed, their wires from it disconnected; saved with this file), or '
                           '"others": "leave" to leave them as they are (they will not validate)')
    if others == "update":
        note = f"deleted the references to {shown} in the other diagrams that use {file} too: {files}"
        unwired = [f"{other.shown}: {', '.join(targets)}" for other, _, targets in hits if targets]
        if unwired:
            note += (f"; the inputs it fed there are unconnected ({'; '.join(unwired)}), "
                     "so they will not validate until connected")
        ws.notes.append(note)
        return
    ws.notes.append(f"left as they are, referring to {shown}, which is deleted: {files} "
                    f"(used by {tops}; they will not validate until fixed)")


def _disconnect_one(ws: Workspace, chain: tuple[str, ...], name: str) -> tuple[str, bool] | None:
    """Disconnect one wire from block `name` of level `chain` (or into it, for a subsystem's
    Inport): (the input it was, whether the block fed it), or None when none is left."""
    d = ws.load()
    lvl = ws.level(chain, d)
    for at, prefix in _levels_up(lvl):
        for bname, spec in at.diagram.blocks.items():
            refs = spec.inputs if isinstance(spec.inputs, dict) else dict(enumerate(spec.inputs or []))
            for port, ref in refs.items():
                if _points_at(ref.text, prefix, name):
                    if isinstance(port, int):
                        ins, _ = spec_ports(spec, at.diagram)
                        if port >= len(ins):
                            continue
                        port = ins[port]
                    target = "/".join(at.chain + (bname,)) + "." + port
                    disconnect_text(ws, d, target)
                    return target, True
    if lvl.parent is not None and lvl.diagram.blocks[name].type == "Inport":
        sub = lvl.parent.diagram.blocks[chain[-1]]
        fed = sub.inputs if isinstance(sub.inputs, dict) else dict(enumerate(sub.inputs or []))
        inports = [n for n, s in lvl.diagram.blocks.items() if s.type == "Inport"]
        if name in fed or inports.index(name) in fed:
            target = "/".join(chain) + "." + name
            disconnect_text(ws, d, target)
            return target, False
    return None
