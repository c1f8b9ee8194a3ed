"""Block reference text, for 'blockrun blocks' and the generated docs/blocks pages."""
from __future__ import annotations

import inspect
import re
import textwrap
from types import UnionType
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic_core import PydanticUndefined

from ..model import registry
from ..model.block import Block
from ..model.constraints import constraint_text
from ..model.params import NumericMarker


def _default(f: Any) -> str:
    if f.is_required():
        return "required"
    v = f.default_factory() if f.default_factory is not None else f.default
    if v is PydanticUndefined:
        return "required"
    return repr(v) if isinstance(v, str) else str(v)


def _describe_type(ann: Any) -> str:
    origin, args = get_origin(ann), get_args(ann)
    if origin is Annotated:
        base = args[0]
        if any(isinstance(m, NumericMarker) for m in args[1:]):
            if get_origin(base) in (Union, UnionType):
                return "number or vector (or expression)"
            depth = 0
            while get_origin(base) is list:
                depth, base = depth + 1, get_args(base)[0]
            return ("number", "vector", "matrix")[min(depth, 2)] + " (or expression)"
        return _describe_type(base)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (Union, UnionType):
        parts = [a for a in args if a is not type(None)]
        text = " or ".join(_describe_type(a) for a in parts)
        return text + (" (optional)" if len(parts) < len(args) else "")
    if origin is list:
        return f"list of {_describe_type(args[0])}" if args else "list"
    if origin is dict:
        return "mapping"
    return {int: "integer", float: "number", bool: "boolean", str: "string"}.get(ann, getattr(ann, "__name__", str(ann)))


def _type_name(f: Any) -> str:
    if f.metadata:
        return _describe_type(Annotated[(f.annotation, *f.metadata)])
    return _describe_type(f.annotation)


def _port_text(port: Any, is_input: bool) -> str:
    shape = "inferred" if port.shape is None else ("scalar" if port.shape == () else f"vector of {port.shape[0]}")
    ft = "" if not is_input else ("" if port.feedthrough else ", no direct feedthrough")
    desc = f" — {port.description}" if port.description else ""
    unit = f" [{port.unit}]" if getattr(port, "unit", "") else ""
    return f"{port.name} ({port.dtype}, {shape}{ft}){unit}{desc}"


def _example_ports(cls: type[Block]) -> tuple[tuple, tuple]:
    """Ports of the example instance (ports may depend on params)."""
    try:
        inst = cls(cls.Params.model_validate(dict(cls.example)))
    except (ValueError, TypeError):  # pydantic's ValidationError is a ValueError
        return cls.inputs, cls.outputs
    return inst.input_ports(), inst.output_ports()


_LITERAL = re.compile(r"``(.+?)``", re.DOTALL)
_REFERENCE = re.compile(r"(?<![`\w])`([^`\n]+)`(?![`\w])")
# A line that starts a new item of a docstring paragraph ("Ports: ...", "- ...", "1. ...").
_ITEM = re.compile(r"^(?:[-*] |\d+[.)] |[A-Z][\w ()-]{0,30}: )")


def plain(text: str) -> str:
    """Docstring text without reStructuredText markup: ````x```` and ```Name``` become x and Name."""
    return _REFERENCE.sub(r"\1", _LITERAL.sub(r"\1", text))


def _wrap_paragraphs(text: str, width: int, indent: str) -> str:
    """Reflow each paragraph (and each item inside one) to ``width`` columns; indented lines
    (formulas, examples) are kept as they are."""
    out: list[str] = []
    item: list[str] = []

    def flush() -> None:
        if item:
            out.extend(textwrap.wrap(" ".join(item), width, initial_indent=indent, subsequent_indent=indent,
                                     break_on_hyphens=False, break_long_words=False) or [indent])
            item.clear()

    for line in text.split("\n"):
        if not line.strip() or line.startswith(" "):
            flush()
            out.append(indent + line if line.strip() else "")
        elif _ITEM.match(line):
            flush()
            item.append(line)
        else:
            item.append(line.strip())
    flush()
    return "\n".join(out)


def block_reference(cls: type[Block], width: int | None = None) -> str:
    """The reference text of one block type (``blockrun blocks TYPE``), markup-free; with
    ``width``, paragraphs are reflowed to that many columns (a terminal's width)."""
    ins, outs = _example_ports(cls)
    doc = plain(inspect.cleandoc(cls.__doc__ or ""))
    body = textwrap.indent(doc, "  ") if width is None else _wrap_paragraphs(doc, max(width, 40), "  ")
    lines = [f"{cls.type_name}  ({cls.family})", "", body, ""]
    lines.append("Inputs:" if ins else "Inputs: none")
    lines += [f"  {_port_text(p, True)}" for p in ins]
    lines.append("Outputs:" if outs else "Outputs: none")
    lines += [f"  {_port_text(p, False)}" for p in outs]
    if outs and cls.unit_from_inputs and not all(p.unit for p in outs):
        which = "its inputs" if "*" in cls.unit_from_inputs else ", ".join(cls.unit_from_inputs)
        lines.append(f"  (outputs without a unit carry the unit of {which} when they agree)")
    fields = {n: f for n, f in cls.Params.model_fields.items() if not f.exclude}
    lines.append("Parameters:" if fields else "Parameters: none")
    for name, f in fields.items():
        must = constraint_text(f, name)
        lines.append(f"  {name}: {_type_name(f)} = {_default(f)}" + (f" ({must})" if must else ""))
        if f.description:
            desc = plain(f.description)
            lines += (textwrap.wrap(desc, max(width, 40), initial_indent="      ", subsequent_indent="      ",
                                    break_on_hyphens=False, break_long_words=False)
                      if width is not None else [f"      {desc}"])
    lines += ["", "Example:", f"  my_{cls.type_name.lower()}:", f"    type: {cls.type_name}"]
    for name, f in fields.items():
        if name in cls.example:
            lines.append(f"    {name}: {cls.example[name]!r}".replace("'", '"'))
        elif f.is_required():
            lines.append(f"    {name}: <{_type_name(f)}>")
    if ins:
        lines.append(f"    inputs: [{', '.join('<signal>' for _ in ins)}]")
    if width is not None:  # ports, params and example lines: continuation lines hang under their start
        lines[3:] = [w for line in lines[3:] for w in _hang(line, max(width, 40))]
    return "\n".join(lines)


def _hang(line: str, width: int) -> list[str]:
    if len(line) <= width:
        return [line]
    lead = " " * (len(line) - len(line.lstrip()) + 4)
    return textwrap.wrap(line, width, subsequent_indent=lead, break_on_hyphens=False,
                         break_long_words=False, drop_whitespace=True) or [line]


def block_table(width: int | None = None) -> str:
    """Every block type by family with its one-line summary (``blockrun blocks``); with
    ``width``, summaries wrap under themselves to fit that many columns."""
    by_family: dict[str, list[type[Block]]] = {}
    for cls in registry.all_types().values():
        by_family.setdefault(cls.family, []).append(cls)
    name_width = max(len(n) for n in registry.all_types())
    hang = " " * (name_width + 4)
    lines = []
    for fam in sorted(by_family):
        lines.append(f"{fam}:")
        for cls in by_family[fam]:
            row = f"  {cls.type_name:<{name_width}}  {plain(cls.summary())}"
            if width is None:
                lines.append(row)
            else:
                lines += textwrap.wrap(row, max(width, name_width + 24), subsequent_indent=hang,
                                       break_on_hyphens=False, break_long_words=False)
    lines.append("")
    lines.append("'blockrun blocks TYPE' describes one block.")
    return "\n".join(lines)
