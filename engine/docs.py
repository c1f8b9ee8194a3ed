"""Block reference text, for 'blockrun blocks' and the generated docs/blocks pages."""
from __future__ import annotations

import inspect
import textwrap
from typing import Any

from pydantic_core import PydanticUndefined

from . import registry
from .block import Block


def _default(f: Any) -> str:
    if f.is_required():
        return "required"
    v = f.default_factory() if f.default_factory is not None else f.default
    if v is PydanticUndefined:
        return "required"
    return repr(v) if isinstance(v, str) else str(v)


def _type_name(f: Any) -> str:
    ann = f.annotation
    text = getattr(ann, "__name__", None) or str(ann)
    return text.replace("typing.", "")


def _port_text(port: Any, is_input: bool) -> str:
    shape = "inferred" if port.shape is None else ("scalar" if port.shape == () else f"vector of {port.shape[0]}")
    ft = "" if not is_input else ("" if port.feedthrough else ", no direct feedthrough")
    desc = f" — {port.description}" if port.description else ""
    return f"{port.name} ({port.dtype}, {shape}{ft}){desc}"


def _example_ports(cls: type[Block]) -> tuple[tuple, tuple]:
    """Ports of a default instance when one can be made (they may depend on params)."""
    try:
        inst = cls(cls.Params.model_validate({}))
        return inst.input_ports(), inst.output_ports()
    except Exception:  # required params: fall back to the class declaration
        return cls.inputs, cls.outputs


def block_reference(cls: type[Block]) -> str:
    ins, outs = _example_ports(cls)
    lines = [f"{cls.type_name}  ({cls.family})", "", textwrap.indent(inspect.cleandoc(cls.__doc__ or ""), "  "), ""]
    lines.append("Inputs:" if ins else "Inputs: none")
    lines += [f"  {_port_text(p, True)}" for p in ins]
    lines.append("Outputs:" if outs else "Outputs: none")
    lines += [f"  {_port_text(p, False)}" for p in outs]
    fields = cls.Params.model_fields
    lines.append("Parameters:" if fields else "Parameters: none")
    for name, f in fields.items():
        lines.append(f"  {name}: {_type_name(f)} = {_default(f)}")
        if f.description:
            lines.append(f"      {f.description}")
    lines += ["", "Example:", f"  my_{cls.type_name.lower()}:", f"    type: {cls.type_name}"]
    for name, f in fields.items():
        if f.is_required():
            lines.append(f"    {name}: <{_type_name(f)}>")
    if ins:
        lines.append(f"    inputs: [{', '.join('<signal>' for _ in ins)}]")
    return "\n".join(lines)


def block_table() -> str:
    by_family: dict[str, list[type[Block]]] = {}
    for cls in registry.all_types().values():
        by_family.setdefault(cls.family, []).append(cls)
    width = max(len(n) for n in registry.all_types())
    lines = []
    for fam in sorted(by_family):
        lines.append(f"{fam}:")
        for cls in by_family[fam]:
            lines.append(f"  {cls.type_name:<{width}}  {cls.summary()}")
    lines.append("")
    lines.append("'blockrun blocks TYPE' describes one block.")
    return "\n".join(lines)
