"""The port names of a block as written in a diagram level, for checking wires before they exist.

A block's ports may depend on its parameters (a Sum has one input per sign): the params are
evaluated in the level's own scope (its params as written, without a parent's overrides).
When they cannot be evaluated there (they name a param only the parent sets), the ports its
class declares are used; the engine's validation of the edited diagram has the last word.
"""
from __future__ import annotations

from typing import Any

import pydantic

from ...format.diagram import BlockSpec, Diagram
from ...base.errors import DiagramError
from ...base.expr import ExprError
from ...model.params import Scope


def _instance(spec_cls: type, raw: dict[str, Any], d: Diagram) -> Any:
    scope = Scope(d.params, d.file, {k: d.params.loc_of(k) for k in d.params})
    try:
        return spec_cls(spec_cls.Params.model_validate(raw, context={"scope": scope}))
    except (pydantic.ValidationError, DiagramError, ExprError, ValueError, TypeError):
        return None


def ports(spec_cls: type, raw: dict[str, Any], d: Diagram, sub: Diagram | None = None) -> tuple[list[str], list[str]]:
    """(input port names, output port names) of a block of class `spec_cls` with params `raw`
    at level `d`; a subsystem's are its Inport and Outport blocks (`sub`), in file order."""
    if sub is not None:
        return ([n for n, s in sub.blocks.items() if s.type == "Inport"],
                [n for n, s in sub.blocks.items() if s.type == "Outport"])
    block = _instance(spec_cls, raw, d)
    if block is None:
        return [p.name for p in spec_cls.inputs], [p.name for p in spec_cls.outputs]
    return [p.name for p in block.input_ports()], [p.name for p in block.output_ports()]


def spec_ports(spec: BlockSpec, d: Diagram) -> tuple[list[str], list[str]]:
    return ports(spec.cls, dict(spec.params), d, spec.sub)
