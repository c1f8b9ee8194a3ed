"""The edit operations, one function each, and `apply`: the one entry point that the command
line (`blockrun edit --apply`) and the editor page both call.

An operation is a JSON object with an ``op`` field (docs/editor.md lists them). Block names
inside subsystems are written ``SUB/BLOCK`` (``controller/vertical/p_z``) and edit the file the
subsystem is written in. Each operation edits the text at the nodes it changes and nothing
else (see yamltext); the next one sees the text as edited.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import yaml

from ...base import names
from ...model import registry
from ...format.diagram import BLOCK_KEYS, SIM_KEYS, WHY_BLOCK, Diagram
from ...base.errors import DiagramError, Location
from . import yamltext as yt
from .connections import connect_text, disconnect_text, input_ports, output_ref
from . import listedit, recording
from .sections import next_top_key as _next_top_key, nested_flow as _nested_flow, section_text as _section_text
from .figures import set_figures
from .deletion import delete_block
from .references import rename_block
from .values import (block_param_text, expression_text, expression_value, position, reraise_load,
                     simulation_text)
from .workspace import a, Level, OpError, Workspace, near_hint, split_path

#: op name -> (required fields, optional fields)
OPS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "set": (("path", "value"), ()),
    "add_block": (("name", "type"), ("params", "inputs")),
    "connect": (("from", "to"), ()),
    "disconnect": (("to",), ()),
    "delete_block": (("name",), ("others",)),
    "rename_block": (("name", "new"), ("others",)),
    "move": (("name", "x", "y"), ()),
    **recording.RECORD_OPS,
}
SET_SECTIONS = ("params", "simulation", "blocks", "plots", "metrics")


@dataclass
class ApplyResult:
    """What `apply` did: the files whose text changed, and the engine's verdict on the result
    (`error` is the located message of `blockrun validate`, None when it validates)."""

    changed: list[str] = field(default_factory=list)
    error: DiagramError | None = None
    summary: str = ""
    notes: list[str] = field(default_factory=list)   # what an op wants said (other diagrams left as they were)

    @property
    def valid(self) -> bool:
        return self.error is None


def apply(ws: Workspace, ops: Any, source: str = "<edits>",
          op_locs: list[Location] | None = None, validate: bool = True) -> ApplyResult:
    """Apply the list `ops` to the workspace's texts in order, then validate the result with the
    engine. A bad op raises a DiagramError naming it ('op 3 (connect): ...', counted from 1, at
    `op_locs[i]` in `source`) and leaves every text as it was before the call."""
    if not isinstance(ops, list):
        raise DiagramError(f"the edits must be a JSON list of operations, not {type(ops).__name__}",
                           Location(source), hint='for example [{"op": "set", "path": "params.k", "value": 2}]')
    before = ws.snapshot()
    ws.notes = []
    for i, op in enumerate(ops):
        loc = op_locs[i] if op_locs and i < len(op_locs) else Location(source)
        label = f"op {i + 1}" + (f" ({op['op']})" if isinstance(op, dict) and isinstance(op.get("op"), str) else "")
        try:
            run_op(ws, op)
        except OpError as exc:
            ws.restore(before)
            raise DiagramError(f"{label}: {exc.message}", loc, hint=exc.hint) from None
        except DiagramError as exc:  # the diagram as this op left it does not load
            ws.restore(before)
            bad = reraise_load(exc)
            raise DiagramError(f"{label}: {bad.message}", loc, hint=bad.hint) from None
    result = ApplyResult(changed=[doc.shown for doc in ws.changed()], notes=list(ws.notes))
    if validate:
        result.error, result.summary = check(ws)
    return result


def check(ws: Workspace) -> tuple[DiagramError | None, str]:
    """Load and compile the edited diagram as `blockrun validate` does: (its error or None, the summary)."""
    from ...plan.compiler import compile
    try:
        plan = compile(ws.load())
    except DiagramError as exc:
        return exc, ""
    return None, (f"{len(plan.nodes)} blocks, {plan.nx} continuous states, "
                  f"{plan.n_steps} steps of {plan.dt:g} s, {plan.solver.name}")


def run_op(ws: Workspace, op: Any) -> None:
    if not isinstance(op, dict):
        raise OpError(f"an operation must be a JSON object, not {op!r}", hint='e.g. {"op": "move", ...}')
    name = op.get("op")
    if name not in OPS:
        raise OpError(f"unknown op {name!r}" if "op" in op else "the operation has no 'op' field",
                      hint=near_hint(name, OPS, "ops") if isinstance(name, str) else "ops: " + ", ".join(OPS))
    required, optional = OPS[name]
    for key in required:
        if key not in op:
            raise OpError(f"missing field '{key}'", hint=f"a {name} op has: {', '.join(required + optional)}")
    for key in op:
        if key != "op" and key not in required + optional:
            raise OpError(f"unknown field '{key}'", hint=near_hint(key, required + optional, "fields"))
    try:
        diagram = ws.load()
    except DiagramError as exc:
        raise reraise_load(exc) from None
    HANDLERS[name](ws, diagram, op)


# -- set ----------------------------------------------------------------------------------------

def _set(ws: Workspace, diagram: Diagram, op: dict) -> None:
    chain, rest = split_path(op["path"], "path")
    parts = rest.split(".")
    lvl = ws.level(chain, diagram)
    section, keys = parts[0], parts[1:]
    if section not in SET_SECTIONS:
        raise OpError(f"cannot set {rest!r}: a path starts with {', '.join(SET_SECTIONS)}",
                      hint=near_hint(section, SET_SECTIONS) or "e.g. params.k1_z, simulation.dt, blocks.kx.gain")
    value, what = op["value"], f"'{op['path']}'"
    if section == "params":
        if len(keys) != 1:
            raise OpError(f"{what}: write params.NAME", hint="e.g. params.k1_z")
        names.check(names.IDENTIFIER, keys[0], Location(), "param name", "param names are used in expressions")
        if value is None:
            return _remove(lvl, ("params", keys[0]), what)
        expression_value(value, what)
        return _write(lvl, ("params",), keys, lambda style: expression_text(expression_value(value, what), style))
    if section in ("plots", "metrics"):
        return set_figures(lvl, section, keys, value, what)
    if section == "simulation":
        if len(keys) != 1 or keys[0] not in SIM_KEYS:
            raise OpError(f"{what}: simulation settings are {', '.join(SIM_KEYS)}",
                          hint=near_hint(keys[-1] if keys else "", SIM_KEYS))
        if value is None:
            return _remove(lvl, ("simulation", keys[0]), what)
        simulation_text(keys[0], value, what)
        return _write(lvl, ("simulation",), keys, lambda style: simulation_text(keys[0], value, what, style),
                      flow=True)
    if len(keys) < 2:
        raise OpError(f"{what}: write blocks.BLOCK.PARAM", hint="e.g. blocks.kx.gain")
    spec = lvl.block(keys[0])
    param = keys[1]
    if param == "inputs":
        raise OpError(f"{what}: wires are set with connect and disconnect",
                      hint='{"op": "connect", "from": ..., "to": ...}')
    if param == "type":
        if registry.get(value if isinstance(value, str) else "") is None:
            raise OpError(f"{what}: unknown block type {value!r}", hint=registry.suggest(str(value)))
        return _write(lvl, ("blocks",), keys, lambda style: yt.scalar_text(value, style))
    fields = spec.cls.Params.model_fields
    if param not in fields:
        raise OpError(f"no parameter '{param}' on block '{keys[0]}' ({a(spec.type)})",
                      hint=near_hint(param, fields, f"{spec.type} takes"))
    if value is None:
        return _remove(lvl, ("blocks",) + tuple(keys), what)
    if len(keys) > 2:  # inside a mapping parameter, e.g. a subsystem's params
        block_param_text(spec.cls, param, {keys[-1]: 0}, what)  # the parameter takes a mapping
        text = lambda style: expression_text(expression_value(value, what), style)  # noqa: E731
    else:
        text = lambda style: block_param_text(spec.cls, param, value, what, style)  # noqa: E731
    text("")
    _write(lvl, ("blocks",), keys, text, before="inputs")


def _write(lvl: Level, section: tuple[str, ...], keys: list[str], text: Callable[[str], str],
           before: str | None = None, flow: bool = False) -> None:
    """Set the value at `section` + `keys` under the level's mapping to `text(style)`, creating
    the mappings on the way (a missing section goes where TOP_KEYS puts it)."""
    doc = lvl.doc
    path = section + tuple(keys)
    node = lvl.mapping()
    for depth, key in enumerate(path):
        found = yt.entry(node, key)
        if found is None:
            if depth == 0:
                value_text = _section_text(doc.text, node, path[1:], text(""), flow)
                doc.text = yt.insert_entry(doc.text, node, key, value_text, before=_next_top_key(node, key))
            else:  # `before` places a new entry of a block's own mapping (a parameter before 'inputs')
                doc.text = yt.insert_entry(doc.text, node, key, _nested_flow(path[depth + 1:], text("")),
                                           before=before if depth == 2 else None)
            return
        knode, vnode = found
        if depth == len(path) - 1:
            style = vnode.style if getattr(vnode, "style", None) in ('"', "'") else ""
            new_text = text(style)
            if yt.same_value(doc.text[yt.start(vnode):yt.end(doc.text, vnode)], new_text):
                return
            if isinstance(vnode, yaml.SequenceNode) and vnode.value:  # a list: only the elements that changed
                whole, new_node = listedit.compose_value(new_text)
                if isinstance(new_node, yaml.SequenceNode) and new_node.value:
                    doc.text = yt.splice_all(doc.text, listedit.sequence_edits(doc.text, vnode, whole, new_node))
                    return
            doc.text = yt.replace_value(doc.text, knode, vnode, new_text)
            return
        if isinstance(vnode, yaml.ScalarNode) and vnode.tag.endswith(":null"):  # 'key:' with nothing yet
            doc.text = yt.replace_value(doc.text, knode, vnode, _nested_flow(path[depth + 1:], text("")))
            return
        if not isinstance(vnode, yaml.MappingNode):
            raise OpError(f"'{'.'.join(path[:depth + 1])}' is not a mapping", hint="set it as a whole")
        node = vnode


def _remove(lvl: Level, path: tuple[str, ...], what: str) -> None:
    """Remove the entry at `path`; a mapping it leaves empty goes with it (a section, a block's
    mapping parameter), never the level's own mapping or a block's."""
    nodes = [lvl.mapping()]
    for key in path[:-1]:
        found = yt.entry(nodes[-1], key)
        if found is None or not isinstance(found[1], yaml.MappingNode):
            raise OpError(f"{what} is not set, so there is nothing to remove")
        nodes.append(found[1])
    if yt.entry(nodes[-1], path[-1]) is None:
        raise OpError(f"{what} is not set, so there is nothing to remove")
    depth = len(path) - 1
    while depth > 0 and len(nodes[depth].value) == 1 and path[:depth] != ("blocks",) and len(path[:depth]) != 2:
        depth -= 1
    lvl.doc.text = yt.remove_entry(lvl.doc.text, nodes[depth], path[depth])


# -- blocks -------------------------------------------------------------------------------------

def _add_block(ws: Workspace, diagram: Diagram, op: dict) -> None:
    chain, name = split_path(op["name"], "name")
    lvl = ws.level(chain, diagram)
    problem = names.explain(names.IDENTIFIER, name)
    if problem:
        raise OpError(f"block name {name!r}: {problem}", hint=WHY_BLOCK)
    if name in lvl.diagram.blocks:
        raise OpError(f"a block '{name}' already exists{lvl.where()}", hint="choose another name, or rename_block it")
    tname = op["type"]
    cls = registry.get(tname) if isinstance(tname, str) else None
    if cls is None:
        raise OpError(f"unknown block type {tname!r}", hint=registry.suggest(str(tname)))
    params = op.get("params") or {}
    if not isinstance(params, dict):
        raise OpError(f"'params' must be an object of parameter values, not {params!r}")
    fields = cls.Params.model_fields
    items = [("type", yt.scalar_text(tname))]
    for key, value in params.items():
        if key not in fields or key in BLOCK_KEYS:
            raise OpError(f"no parameter '{key}' on {a(tname)} block", hint=near_hint(key, fields, f"{tname} takes"))
        items.append((key, block_param_text(cls, key, value, f"'params.{key}'")))
    if "inputs" in op:
        ins, _ = input_ports(cls, params, lvl, name)
        items.append(("inputs", _inputs_text(op["inputs"], ins, lvl, name)))
    blocks = yt.entry(lvl.mapping(), "blocks")[1]
    lvl.doc.text = yt.insert_entry(lvl.doc.text, blocks, name, _block_text(lvl.doc.text, blocks, name, items))


def _inputs_text(raw: Any, ports: list[str], lvl: Level, name: str) -> str:
    if isinstance(raw, str):
        raw = [raw]
    if isinstance(raw, list):
        if len(raw) > len(ports):
            raise OpError(f"{len(raw)} inputs given, but the block has {len(ports)} ({', '.join(ports) or 'none'})")
        return "[" + ", ".join(yt.scalar_text(output_ref(r, lvl, f"input {i + 1}", name))
                               for i, r in enumerate(raw)) + "]"
    if isinstance(raw, dict):
        for port in raw:
            if port not in ports:
                raise OpError(f"no input port '{port}' on the new block", hint=near_hint(port, ports, "ports"))
        return "{" + ", ".join(f"{p}: {yt.scalar_text(output_ref(r, lvl, f'input {p!r}', name))}"
                               for p, r in raw.items()) + "}"
    raise OpError(f"'inputs' must be a list of signals or an object port: signal, not {raw!r}")


def _block_text(text: str, blocks: Any, name: str, items: list[tuple[str, str]]) -> str:
    """A new block entry's value, in the style of its siblings: a flow mapping when most of them
    are (aligned to their column when they all share one), else block lines."""
    values = [v for _, v in blocks.value]
    flow = sum(1 for v in values if v.flow_style) * 2 >= len(values) if values else True
    if flow:
        body = "{" + ", ".join(f"{k}: {v}" for k, v in items) + "}"
        columns = {yt.column(text, yt.start(v)) - yt.column(text, yt.start(k))
                   for k, v in blocks.value if v.flow_style}
        width = columns.pop() if len(columns) == 1 else 0
        return " " * max(width - len(name) - 2, 0) + body
    block_values = [v for v in values if not v.flow_style and v.value]
    indent = (yt.column(text, yt.start(block_values[-1].value[0][0])) if block_values
              else yt.column(text, yt.start(blocks.value[0][0])) + 2)
    nl = yt.newline_of(text)
    return "".join(f"{nl}{' ' * indent}{k}: {v}" for k, v in items)


def _connect(ws: Workspace, diagram: Diagram, op: dict) -> None:
    connect_text(ws, diagram, op["from"], op["to"])


def _disconnect(ws: Workspace, diagram: Diagram, op: dict) -> None:
    disconnect_text(ws, diagram, op["to"])


def _delete(ws: Workspace, diagram: Diagram, op: dict) -> None:
    chain, name = split_path(op["name"], "name")
    delete_block(ws, chain, name, op.get("others", "refuse"))


def _rename(ws: Workspace, diagram: Diagram, op: dict) -> None:
    chain, name = split_path(op["name"], "name")
    rename_block(ws, ws.level(chain, diagram), name, op["new"], op.get("others", "refuse"))


def _move(ws: Workspace, diagram: Diagram, op: dict) -> None:
    chain, name = split_path(op["name"], "name")
    lvl = ws.level(chain, diagram)
    lvl.block(name)
    x, y = position(op["x"], "x"), position(op["y"], "y")
    value = f"[{yt.number_text(x)}, {yt.number_text(y)}]"
    mapping = lvl.mapping()
    layout = yt.entry(mapping, "layout")
    if layout is None:
        lvl.doc.text = yt.insert_entry(lvl.doc.text, mapping, "layout",
                                       _section_text(lvl.doc.text, mapping, (name,), value, False))
        return
    _write(lvl, ("layout",), [name], lambda style: value)


HANDLERS: dict[str, Callable[[Workspace, Diagram, dict], None]] = {
    "set": _set, "add_block": _add_block, "connect": _connect, "disconnect": _disconnect,
    "delete_block": _delete, "rename_block": _rename, "move": _move, **recording.HANDLERS,
}
