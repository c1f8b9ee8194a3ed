"""The ``plots:`` and ``metrics:`` sections edited by `set` ops, at the top level:

    {"op": "set", "path": "metrics.rms_z", "value": "rms(z - z_d)"}        a metric (null removes it)
    {"op": "set", "path": "plots.position.title", "value": "altitude"}     a figure's setting
    {"op": "set", "path": "plots.position.panels.0.signals", "value": ["z", "x"]}
    {"op": "set", "path": "plots.position.panels.2", "value": {"signals": ["psi"], "unit": "deg"}}
    {"op": "set", "path": "plots.speed", "value": {"panels": [{"signals": ["vx"]}]}}   a new figure

A path goes down mappings by key and lists by index (0 first; the list's length appends an
item). A missing entry is added (the section where the format's key order puts it), a value
set where one is written replaces it (a list element by element, as for a block parameter),
and ``null`` removes the entry with its lines; a mapping or list left empty goes with it, up
to the section. The values are written as flow YAML that reads back as the value given; the
engine's validation of the result (the record columns a plot draws, a metric's reducers) has
the last word. ``plots.N`` (a number) names the N-th figure, as written.
"""
from __future__ import annotations

from typing import Any

import yaml

from ...format.plots import PANEL_KEYS, PLOT_KEYS
from . import listedit
from . import yamltext as yt
from .sections import nested_flow, next_top_key, section_text
from .workspace import Level, OpError, near_hint

FIGURE_KEYS = tuple(dict.fromkeys(k for keys in PLOT_KEYS.values() for k in keys))



def set_figures(lvl: Level, section: str, keys: list[str], value: Any, what: str) -> None:
    """The `set` of `section` ('plots' or 'metrics') + `keys` to `value` at the level `lvl` (the top)."""
    if lvl.chain:
        raise OpError(f"{what}: '{section}' is the top diagram's (a run plots and measures what it records)",
                      hint=f"write the path without 'SUB/': {section}.{'.'.join(keys) or 'NAME'}")
    if not keys:
        raise OpError(f"{what}: write {section}.NAME", hint="e.g. metrics.rms_z or plots.position.title")
    text = _value_text(section, keys, value, what)
    doc = lvl.doc
    root = lvl.mapping()
    found = yt.entry(root, section)
    if found is not None and section == "plots" and keys[0].isdigit():
        figures = found[1].value if isinstance(found[1], yaml.MappingNode) else []
        if int(keys[0]) >= len(figures):
            raise OpError(f"{what}: there are {len(figures)} figures", hint="name a figure by its name or 0, 1, ...")
        keys = [figures[int(keys[0])][0].value] + keys[1:]
    if value is None:
        return _remove(lvl, [section] + keys, what)
    if found is None:
        value_text = section_text(doc.text, root, tuple(keys), text(""), False)
        doc.text = yt.insert_entry(doc.text, root, section, value_text, before=next_top_key(root, section))
        return
    _put(lvl, found[1], keys, text, what)


def _value_text(section: str, keys: list[str], value: Any, what: str) -> Any:
    """The checked value as a function of the quoting style of the text it replaces."""
    if section == "metrics":
        if len(keys) != 1:
            raise OpError(f"{what}: write metrics.NAME", hint="a metric is one expression, e.g. rms(z - z_d)")
        if value is not None and (not isinstance(value, str) or not value.strip()):
            raise OpError(f"{what}: a metric is an expression string, not {value!r}",
                          hint='e.g. "max(z) - 1" (its reducers and columns are checked with the diagram)')
    else:
        _check_plot_path(keys[1:], what)
        if isinstance(value, (bool, int, float)):
            value = str(value)   # a label or a unit is text
    if value is None:
        return None

    def text(style: str) -> str:
        out = yt.flow_text(value, style)
        yt.check_reads_back(out, value)
        return out
    text("")
    return text


def _check_plot_path(keys: list[str], what: str) -> None:
    """FIGURE.KEY, FIGURE.panels.I.KEY and a list's index after either."""
    allowed, where = FIGURE_KEYS, "a figure"
    for depth, key in enumerate(keys):
        if depth in (1, 3) and key.isdigit():
            continue
        if depth == 1 and keys[0] == "panels":
            raise OpError(f"{what}: panels are counted, 0 first, not '{key}'", hint="e.g. plots.position.panels.0.signals")
        if depth > 2 or key not in allowed:
            raise OpError(f"{what}: {where} has no '{key}'", hint=near_hint(key, allowed, f"{where} takes"))
        if depth == 0 and key == "panels":
            allowed, where = PANEL_KEYS, "a panel"


def _put(lvl: Level, node: Any, keys: list[str], text: Any, what: str) -> None:
    doc = lvl.doc
    for depth, key in enumerate(keys):
        last = depth == len(keys) - 1
        if isinstance(node, yaml.SequenceNode):
            index = _index(key, len(node.value), what)
            if index == len(node.value):
                if not last:
                    raise OpError(f"{what}: item {index} is not there yet", hint="set the whole item first")
                doc.text = yt.append_item(doc.text, node, text(""))
                return
            item = node.value[index]
            if last:
                return _replace(lvl, None, item, text)
            node = item
            continue
        if not isinstance(node, yaml.MappingNode):
            raise OpError(f"{what}: '{'.'.join(keys[:depth])}' is not a mapping or a list", hint="set it as a whole")
        found = yt.entry(node, key)
        if found is None:
            doc.text = yt.insert_entry(doc.text, node, key, nested_flow(tuple(keys[depth + 1:]), text("")))
            return
        if last:
            return _replace(lvl, found[0], found[1], text)
        if isinstance(found[1], yaml.ScalarNode) and found[1].tag.endswith(":null"):
            doc.text = yt.replace_value(doc.text, found[0], found[1], nested_flow(tuple(keys[depth + 1:]), text("")))
            return
        node = found[1]


def _index(key: str, n: int, what: str) -> int:
    if not key.isdigit() or int(key) > n:
        raise OpError(f"{what}: '{key}' is not an index from 0 to {n} of a list of {n}",
                      hint="items count from 0; the list's length adds one at its end")
    return int(key)


def _replace(lvl: Level, knode: Any, vnode: Any, text: Any) -> None:
    """The value `vnode` (of key `knode`, or a list item when None) replaced by `text(style)`:
    nothing when it reads the same, a list element by element, else the value's text."""
    doc = lvl.doc
    style = vnode.style if getattr(vnode, "style", None) in ('"', "'") else ""
    new_text = text(style)
    if yt.same_value(doc.text[yt.start(vnode):yt.end(doc.text, vnode)], new_text):
        return
    if isinstance(vnode, yaml.SequenceNode) and vnode.value:
        whole, new_node = listedit.compose_value(new_text)
        if isinstance(new_node, yaml.SequenceNode) and new_node.value:
            doc.text = yt.splice_all(doc.text, listedit.sequence_edits(doc.text, vnode, whole, new_node))
            return
    if knode is not None:
        doc.text = yt.replace_value(doc.text, knode, vnode, new_text)
    elif yt.is_block(vnode):
        raise OpError("a list item written over several lines is replaced through its own entries",
                      hint="set ITEM.KEY for each entry, or null the item and set it again")
    else:
        doc.text = yt.splice_aligned(doc.text, yt.start(vnode), yt.end(doc.text, vnode), new_text)


def _remove(lvl: Level, path: list[str], what: str) -> None:
    """The entry at `path` removed; a mapping or list it leaves empty goes too, up to the section."""
    nodes = [lvl.mapping()]
    for key in path:
        node = nodes[-1]
        if isinstance(node, yaml.SequenceNode) and key.isdigit() and int(key) < len(node.value):
            nodes.append(node.value[int(key)])
            continue
        found = yt.entry(node, key) if isinstance(node, yaml.MappingNode) else None
        if found is None:
            present = [k.value for k, _ in node.value] if isinstance(node, yaml.MappingNode) else []
            raise OpError(f"{what} is not set, so there is nothing to remove",
                          hint=near_hint(key, present, "there is") or "null removes an entry that is written")
        nodes.append(found[1])
    depth = len(path) - 1
    while depth > 0 and len(nodes[depth].value) == 1:
        depth -= 1
    parent, key = nodes[depth], path[depth]
    if isinstance(parent, yaml.SequenceNode):
        lvl.doc.text = yt.remove_item(lvl.doc.text, parent, int(key))
    else:
        lvl.doc.text = yt.remove_entry(lvl.doc.text, parent, key)
