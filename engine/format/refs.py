"""Signal references as a diagram writes them: ``block`` (its only output), ``block.port``,
``sub.block.port`` inside subsystems. Here they are checked for their spelling only; what they
point at is resolved when the diagram is elaborated (engine/plan/elaborate.py).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..base import names
from ..base.errors import DiagramError, Location


@dataclass
class Ref:
    """A signal reference as written (``block``, ``block.port``, ``sub.block.port``)."""

    text: str
    loc: Location


def is_ref(text: str) -> bool:
    """'block', 'block.port', 'sub.block.port': identifiers joined by dots."""
    return all(names.is_valid(names.IDENTIFIER, part) for part in text.split("."))


def parse_ref(value: Any, loc: Location, what: str) -> Ref:
    """`value` as a `Ref` at `loc`; a located error naming `what` if it is not spelled as one."""
    if not isinstance(value, str) or not is_ref(value.strip()):
        raise DiagramError(f"{what} must be a signal reference like 'block' or 'block.port', "
                           f"not {value!r}", loc,
                           hint="a reference names a block, optionally followed by '.port'")
    return Ref(value.strip(), loc)
