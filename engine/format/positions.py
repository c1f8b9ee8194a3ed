"""The ``layout:`` section of a diagram: where the editor draws each block, ``BLOCK: [x, y]``.
Simulation ignores it; its shape is checked like every other section's.
"""
from __future__ import annotations

import math
from typing import Any

from ..base.errors import DiagramError, Location
from .checks import expect_mapping, kind_of, near
from .yamlio import LocDict


def parse_layout(raw: Any, loc: Location, blocks: LocDict) -> dict[str, tuple[float, float]]:
    """The 'layout' section: where the editor draws each block of this diagram, ``BLOCK: [x, y]``
    (canvas units, x to the right, y down). Simulation ignores it; its shape is checked."""
    raw = expect_mapping(raw, loc, "'layout'", hint="write one 'block: [x, y]' entry per block")
    positions = {}
    for bname, pos in raw.items():
        if bname not in blocks:
            close = near(bname, blocks)
            raise DiagramError(f"'layout' names block '{bname}', which this diagram does not have",
                               raw.key_loc(bname), hint=close or "remove the entry, or rename it to a block's name")
        if not _is_position(pos):
            n = len(pos) if isinstance(pos, list) else 0
            shown = (f"a list of {n} value{'s' * (n != 1)}" if isinstance(pos, list) and n != 2 else
                     repr(list(pos)) if isinstance(pos, list) else kind_of(pos))
            raise DiagramError(f"'layout' of block '{bname}' must be a position [x, y] of two finite numbers, "
                               f"not {shown}", raw.loc_of(bname), hint="for example [120, 40]")
        positions[bname] = (float(pos[0]), float(pos[1]))
    return positions


def _is_position(pos: Any) -> bool:
    return (isinstance(pos, list) and len(pos) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in pos))
