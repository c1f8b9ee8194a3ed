"""Wires: `connect` and `disconnect` write a block's ``inputs`` (a list in port order, a mapping
``port: signal`` or one signal), keeping the form it has where that form can say it: a wire
to a port past the end of a list, or the removal of one in its middle, turns the list into
a mapping (a list cannot skip a port)."""
from __future__ import annotations

from typing import Any

import yaml

from ...format.diagram import Diagram
from . import yamltext as yt
from .ports import ports, spec_ports
from .values import reference
from .workspace import a, Level, OpError, Workspace, near_hint, split_path


def input_ports(cls: type, params: dict, lvl: Level, name: str) -> tuple[list[str], list[str]]:
    return ports(cls, params, lvl.diagram)


def output_ref(ref: Any, lvl: Level, what: str, new_block: str | None = None) -> str:
    """`ref`, checked to name an output at level `lvl` (`new_block` is a block being added, whose
    own output may feed it back)."""
    text = reference(ref, what)
    parts = text.split(".")
    head = parts[0]
    if head == new_block:
        return text
    spec = lvl.diagram.blocks.get(head)
    if spec is None:
        raise OpError(f"{what}: no block '{head}'{lvl.where()}", hint=near_hint(head, lvl.diagram.blocks, "blocks"))
    if spec.type == "Outport":
        raise OpError(f"{what}: '{head}' is an Outport: it has no output to connect",
                      hint="connect the signal that feeds the Outport instead")
    _, outs = spec_ports(spec, lvl.diagram)
    if len(parts) == 1:
        if len(outs) != 1:
            raise OpError(f"{what}: block '{head}' has {len(outs)} outputs ({', '.join(outs) or 'none'}); say which",
                          hint=f"e.g. '{head}.{outs[0]}'" if outs else "")
        return text
    if spec.sub is not None and parts[1] not in outs and parts[1] in spec.sub.blocks:
        return text  # 'sub.block.port': inside the subsystem, checked by the engine's validation
    if parts[1] not in outs or (len(parts) > 2 and spec.sub is None):
        raise OpError(f"{what}: no output port '{'.'.join(parts[1:])}' on block '{head}' ({a(spec.type)})",
                      hint=near_hint(parts[1], outs, "its outputs"))
    return text


def _target(ws: Workspace, diagram: Diagram, to: Any) -> tuple[Level, str, str, int, list[str]]:
    chain, rest = split_path(to, "to")
    name, _, port = rest.partition(".")
    lvl = ws.level(chain, diagram)
    spec = lvl.block(name)
    ins, _ = spec_ports(spec, lvl.diagram)
    if not ins:
        raise OpError(f"block '{name}' ({a(spec.type)}) has no inputs")
    if not port:
        if len(ins) != 1:
            raise OpError(f"block '{name}' has {len(ins)} inputs ({', '.join(ins)}); say which",
                          hint=f"e.g. '{name}.{ins[0]}'")
        port = ins[0]
    if port not in ins:
        raise OpError(f"no input port '{port}' on block '{name}' ({a(spec.type)})",
                      hint=near_hint(port, ins, "its inputs"))
    return lvl, name, port, ins.index(port), ins


def _block_node(lvl: Level, name: str) -> Any:
    return yt.entry(yt.entry(lvl.mapping(), "blocks")[1], name)[1]


def _as_mapping(text: str, seq: Any, ports: list[str], drop: int | None = None,
                extra: tuple[str, str] | None = None) -> str:
    """A list of inputs written as the flow mapping ``{port: signal}`` (item `drop` left out,
    `extra` added)."""
    if len(seq.value) > len(ports):
        raise OpError(f"the inputs list has {len(seq.value)} signals for {len(ports)} ports "
                      f"({', '.join(ports)})", hint="remove the extra signals from the list first")
    pairs = [(port, text[yt.start(item):yt.end(text, item)])
             for i, (port, item) in enumerate(zip(ports, seq.value)) if i != drop]
    if extra:
        pairs.append(extra)
    return "{" + ", ".join(f"{p}: {v}" for p, v in pairs) + "}"


def connect_text(ws: Workspace, diagram: Diagram, source: Any, to: Any) -> None:
    lvl, name, port, idx, ins = _target(ws, diagram, to)
    if isinstance(source, str) and "/" in source:
        chain, source = split_path(source, "from")
        if chain != lvl.chain:
            raise OpError("'from' and 'to' must be at the same level", hint="a wire joins blocks of one diagram")
    ref = output_ref(source, lvl, "'from'")
    src = yt.scalar_text(ref)
    doc, block = lvl.doc, _block_node(lvl, name)
    found = yt.entry(block, "inputs")
    if found is None:
        doc.text = yt.insert_entry(doc.text, block, "inputs", f"[{src}]" if idx == 0 else f"{{{port}: {src}}}")
        return
    knode, vnode = found
    if isinstance(vnode, yaml.ScalarNode):  # one signal: the first port
        if idx == 0:
            doc.text = yt.replace_value(doc.text, knode, vnode, src)
        else:
            old = doc.text[yt.start(vnode):yt.end(doc.text, vnode)]
            doc.text = yt.replace_value(doc.text, knode, vnode, f"{{{ins[0]}: {old}, {port}: {src}}}")
    elif isinstance(vnode, yaml.SequenceNode):
        items = vnode.value
        if idx < len(items):
            item = items[idx]
            doc.text = yt.splice_aligned(doc.text, yt.start(item), yt.end(doc.text, item),
                                 yt.scalar_text(ref, item.style or ""))
        elif idx == len(items):
            doc.text = yt.append_item(doc.text, vnode, src)
        else:
            doc.text = yt.replace_value(doc.text, knode, vnode, _as_mapping(doc.text, vnode, ins, extra=(port, src)))
    else:
        entry = yt.entry(vnode, port)
        if entry is not None:
            doc.text = yt.replace_value(doc.text, entry[0], entry[1],
                                        yt.scalar_text(ref, entry[1].style or ""))
        else:
            doc.text = yt.insert_entry(doc.text, vnode, port, src)


def disconnect_text(ws: Workspace, diagram: Diagram, to: Any) -> None:
    lvl, name, port, idx, ins = _target(ws, diagram, to)
    doc, block = lvl.doc, _block_node(lvl, name)
    found = yt.entry(block, "inputs")
    unconnected = OpError(f"input '{port}' of block '{name}' is not connected", hint="nothing to disconnect")
    if found is None:
        raise unconnected
    knode, vnode = found
    if isinstance(vnode, yaml.ScalarNode):
        if idx != 0:
            raise unconnected
        doc.text = yt.remove_entry(doc.text, block, "inputs")
    elif isinstance(vnode, yaml.SequenceNode):
        n = len(vnode.value)
        if idx >= n:
            raise unconnected
        if n == 1:
            doc.text = yt.remove_entry(doc.text, block, "inputs")
        elif idx == n - 1:
            doc.text = yt.remove_item(doc.text, vnode, idx)
        else:
            doc.text = yt.replace_value(doc.text, knode, vnode, _as_mapping(doc.text, vnode, ins, drop=idx))
    else:
        if yt.entry(vnode, port) is None:
            raise unconnected
        if len(vnode.value) == 1:
            doc.text = yt.remove_entry(doc.text, block, "inputs")
        else:
            doc.text = yt.remove_entry(doc.text, vnode, port)
