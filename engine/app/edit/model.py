"""What the editor page draws of one diagram level: its blocks (type, params as written, ports
with dtype, shape and unit), wires, subsystems, positions and the engine's errors.

`level_model(ws, chain, plan, error)` reads the level's blocks from the edited texts (the
params are the text written in the file, so an expression stays an expression) and the types
of the ports from the compiled `plan` (None when the diagram does not compile: the ports are
then named without types). Positions come from the level's ``layout:`` section; the blocks it
does not place are laid out by `autolayout.route_layout` (a long wire between two blocks it
places gets the waypoints that take it between the blocks of the columns it crosses).
"""
from __future__ import annotations

import functools
from typing import Any

import yaml

from ...format.diagram import BlockSpec
from ...base.errors import DiagramError
from ...output.graph import feedback_wires
from . import yamltext as yt
from .autolayout import BLOCK_WIDTH, route_layout
from .ports import spec_ports
from .values import field_kind
from .workspace import Level, Workspace

#: Canvas geometry of a block box [canvas units, the unit of ``layout:``].
PORT_PITCH = 18
HEADER = 30


def block_height(n_ports: int) -> int:
    return HEADER + PORT_PITCH * max(n_ports, 1) + 6


def block_width(type_name: str, ins: list[str], outs: list[str]) -> int:
    """Wide enough for the type's name and the longest input and output names side by side."""
    longest = lambda names: max((len(n) for n in names), default=0)  # noqa: E731
    return int(max(BLOCK_WIDTH, 7 * len(type_name) + 16, 5.6 * (longest(ins) + longest(outs)) + 34))


def _written(text: str, node: Any) -> Any:
    """A value node as the page shows it: a scalar's own text (without quotes), a list as a
    one-line YAML flow list (what a `set` op takes back), a mapping as {key: shown value}."""
    if isinstance(node, yaml.ScalarNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return {k.value: _written(text, v) for k, v in node.value}
    return _flow(text, node)


def _flow(text: str, node: Any) -> str:
    """A node as one line of YAML flow text: a flow collection as written (its line breaks
    and comments left out), a block list item by item."""
    if isinstance(node, yaml.ScalarNode):
        return text[yt.start(node):yt.end(text, node)] if node.style in ('"', "'") else node.value
    if node.flow_style and "#" not in text[yt.start(node):yt.end(text, node)]:
        return " ".join(text[yt.start(node):yt.end(text, node)].split())
    if isinstance(node, yaml.MappingNode):
        return "{" + ", ".join(f"{k.value}: {_flow(text, v)}" for k, v in node.value) + "}"
    return "[" + ", ".join(_flow(text, item) for item in node.value) + "]"


@functools.lru_cache(maxsize=None)
def _schema(cls: type) -> list[dict]:
    """The block's parameter fields for the page's form (from its pydantic Params model)."""
    schema = cls.Params.model_json_schema()
    props = schema.get("properties", {})
    required = set(schema.get("required", []))
    out = []
    for name, sub in props.items():
        out.append({"name": name, "kind": field_kind(cls, name), "description": sub.get("description", ""),
                    "default": sub.get("default"), "required": name in required,
                    "choices": sub.get("enum") or [c.get("const") for c in sub.get("anyOf", []) if "const" in c]})
    return out


class _Types:
    """dtype, shape and unit of the signals of a compiled plan, by signal name."""

    def __init__(self, plan: Any) -> None:
        self.plan = plan
        self.units = {s.id: s.unit for s in plan.signals} if plan is not None else {}
        self.nodes = {nd.path: nd for nd in plan.nodes} if plan is not None else {}

    def signal(self, sid: int | None) -> dict:
        if self.plan is None or sid is None:
            return {}
        s = self.plan.signals[sid]
        return {"dtype": s.dtype, "shape": list(s.shape), "unit": self.units.get(sid, "")}

    def named(self, name: str) -> dict:
        return self.signal(self.plan.names.get(name)) if self.plan is not None else {}


def _wires(spec: BlockSpec, ins: list[str]) -> list[tuple[str, str]]:
    """(input port, reference text) of each wire into a block, as written."""
    if spec.inputs is None:
        return []
    if isinstance(spec.inputs, list):
        return [(port, ref.text) for port, ref in zip(ins, spec.inputs)]
    return [(port, ref.text) for port, ref in spec.inputs.items()]


def _source(ref: str, outs_of: dict[str, list[str]]) -> tuple[str, str]:
    """(block, output port) at this level that a reference names ('sub.block.port' inside a
    subsystem is drawn from the subsystem box, with no port of its own)."""
    parts = ref.split(".")
    head = parts[0]
    outs = outs_of.get(head, [])
    if len(parts) == 1:
        return head, outs[0] if outs else ""
    return head, parts[1] if parts[1] in outs else ""


def level_model(ws: Workspace, chain: tuple[str, ...], plan: Any = None,
                error: DiagramError | None = None) -> dict:
    """The JSON model of the level reached through subsystems `chain` (see the module doc)."""
    lvl = ws.level(chain)
    d = lvl.diagram
    prefix = "".join(f"{c}." for c in chain)
    types = _Types(plan)
    text = lvl.doc.text
    blocks_node = yt.entry(lvl.mapping(), "blocks")[1]
    nodes = {k.value: v for k, v in blocks_node.value}
    blocks, outs_of, ins_of = [], {}, {}
    for name, spec in d.blocks.items():
        ins, outs = spec_ports(spec, d)
        ins_of[name], outs_of[name] = ins, outs
    wires = []
    for name, spec in d.blocks.items():
        for port, ref in _wires(spec, ins_of[name]):
            src, src_port = _source(ref, outs_of)
            wires.append({"from": src, "from_port": src_port, "to": name, "to_port": port, "ref": ref})
    local = [(w["from"], w["to"]) for w in wires]
    for i in feedback_wires(list(d.blocks), [(a, b) for a, b in local if a in d.blocks]):
        wires[i]["feedback"] = True
    fed = {(w["to"], w["to_port"]): w["ref"] for w in wires}
    for name, spec in d.blocks.items():
        node = nodes[name]
        params, rows = {}, {}
        if isinstance(node, yaml.MappingNode):
            params = {k.value: _written(text, v) for k, v in node.value if k.value not in ("type", "inputs")}
            rows = {k.value: [_flow(text, item) for item in v.value] for k, v in node.value  # a list over lines
                    if isinstance(v, yaml.SequenceNode) and yt.is_block(v) and k.value not in ("type", "inputs")}
        pathname = prefix + name
        nd = types.nodes.get(pathname)
        inputs = []
        for i, port in enumerate(ins_of[name]):
            info = {"name": port, "wired": (name, port) in fed}
            if nd is not None and port in nd.in_ports:
                info.update(types.signal(nd.ins[nd.in_ports.index(port)]))
            elif (name, port) in fed:
                info.update(types.named(prefix + fed[(name, port)]))
            inputs.append(info)
        outputs = []
        for port in outs_of[name]:
            info = {"name": port}
            if nd is not None and port in nd.out_ports:
                info.update(types.signal(nd.outs[nd.out_ports.index(port)]))
            else:
                info.update(types.named(f"{pathname}.{port}") or types.named(pathname))
            outputs.append(info)
        blocks.append({"name": name, "type": spec.type, "subsystem": spec.sub is not None,
                       "params": params, "rows": rows, "inputs": inputs, "outputs": outputs, "fields": _schema(spec.cls),
                       "line": spec.loc.line, "file": spec.loc.file,
                       "h": block_height(max(len(inputs), len(outputs))),
                       "w": block_width(spec.type, ins_of[name], outs_of[name])})
    placed = dict(d.layout)
    heights = {b["name"]: b["h"] for b in blocks}
    ports = [(_port_row(outs_of.get(w["from"], []), w["from_port"], heights.get(w["from"])),
              _port_row(ins_of[w["to"]], w["to_port"], heights[w["to"]])) for w in wires]
    auto, routes, crossings_before, crossings = route_layout([b["name"] for b in blocks], local, heights,
                                last=[n for n, spec in d.blocks.items() if spec.type == "Outport"],
                                widths={b["name"]: b["w"] for b in blocks},
                                first=[n for n, spec in d.blocks.items() if spec.type == "Inport"], ports=ports)
    for b in blocks:
        x, y = placed.get(b["name"], auto[b["name"]])
        b["x"], b["y"] = x, y
        b["placed"] = b["name"] in placed
    for i, points in routes.items():   # a long wire between blocks laid out here passes between the blocks
        if wires[i]["from"] not in placed and wires[i]["to"] not in placed:
            wires[i]["points"] = [list(p) for p in points]
    return {"chain": list(chain), "name": d.name, "file": lvl.doc.shown, "blocks": blocks, "wires": wires,
            "params": _section(lvl, "params"), "simulation": _section(lvl, "simulation"),
            "plots": [] if chain else _figures(lvl), "metrics": {} if chain else _section(lvl, "metrics"),
            "record": [] if chain else [{"column": col, "signal": ref.text,   # the unit written, else the signal's
                                         "unit": d.record_units.get(col) or types.named(ref.text).get("unit", "")}
                                        for col, ref in d.record],
            "errors": level_errors(error, lvl, blocks),
            "auto_layout": {"crossings_before": crossings_before, "crossings": crossings}}


def _port_row(ports: list[str], port: str, height: int | None) -> float:
    """Where a port is on its block, as a fraction of the block's height from its top."""
    if not height or port not in ports:
        return 0.5
    return (HEADER + PORT_PITCH * ports.index(port) + PORT_PITCH / 2) / height


def _section(lvl: Level, key: str) -> dict:
    """A top-level mapping of the level ('params', 'simulation') as written, {} when absent."""
    found = yt.entry(lvl.mapping(), key)
    if found is None or not isinstance(found[1], yaml.MappingNode):
        return {}
    return {k.value: _written(lvl.doc.text, v) for k, v in found[1].value}


def _as_written(node: Any) -> Any:
    """A scalar's text, a list's items' texts (a one-element list for a scalar), else None."""
    if isinstance(node, yaml.ScalarNode):
        return node.value
    if isinstance(node, yaml.SequenceNode):
        return [item.value if isinstance(item, yaml.ScalarNode) else "" for item in node.value]
    return None


def _figures(lvl: Level) -> list[dict]:
    """The 'plots' section as the page's form shows it: each figure's settings and panels as written."""
    found = yt.entry(lvl.mapping(), "plots")
    if found is None or not isinstance(found[1], yaml.MappingNode):
        return []
    out = []
    for key, fig in found[1].value:
        if not isinstance(fig, yaml.MappingNode):
            continue
        entry = {"name": key.value, "kind": "time", "panels": []}
        for k, v in fig.value:
            if k.value == "panels" and isinstance(v, yaml.SequenceNode):
                entry["panels"] = [{pk.value: _as_written(pv) for pk, pv in panel.value}
                                   for panel in v.value if isinstance(panel, yaml.MappingNode)]
            else:
                entry[k.value] = _as_written(v)
        out.append(entry)
    return out


def palette() -> list[dict]:
    """Every registered block type (third-party entry-point blocks included), by family then name."""
    from ...model import registry
    types = registry.all_types()
    rows = [{"type": name, "family": getattr(cls, "family", "misc"), "summary": cls.summary()}
            for name, cls in types.items()]
    return sorted(rows, key=lambda r: (r["family"], r["type"]))


def reference(type_name: str) -> dict:
    """A block type's reference text, the text of its docs/blocks page and of `blockrun blocks TYPE`
    (an unknown type: an error with the registry's suggestion)."""
    from ...model import registry
    from ..docs import block_reference
    cls = registry.get(type_name)
    if cls is None:
        return {"type": type_name, "error": f"unknown block type {type_name!r}", "hint": registry.suggest(type_name)}
    return {"type": type_name, "family": getattr(cls, "family", "misc"), "summary": cls.summary(),
            "text": block_reference(cls)}


def level_errors(error: DiagramError | None, lvl: Level, blocks: list[dict]) -> list[dict]:
    """The engine's error as the page shows it: its CLI text and the block of this level it
    names (by its block path, else by the line it is at in this level's file), if any."""
    if error is None:
        return []
    block = ""
    path = error.path.split(".") if error.path else []
    chain = list(lvl.chain)
    if path[:len(chain)] == chain and len(path) > len(chain):
        block = path[len(chain)]
    names = {b["name"] for b in blocks}
    if block not in names:
        block = ""
        same_file = [b for b in blocks if b["file"] == error.loc.file and b["line"] <= error.loc.line]
        if same_file and error.loc.line:
            block = max(same_file, key=lambda b: b["line"])["name"]
    return [{"text": error.format(), "message": error.message, "block": block, "port": path[-1] if block else ""}]
