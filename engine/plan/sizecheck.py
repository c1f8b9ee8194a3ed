"""How wide a plan may be for generated code (`check_size`): apart from the generator, so
that a cached run, which generates nothing, reads the limit without importing it."""
from __future__ import annotations

from .plan import Plan

#: Signal elements above which no fused code is generated: the generator writes one line per
#: element, so 100,000 elements took 8-24 s and up to 2.9 GB to generate, against about 1 s for
#: the whole run interpreted (whose numpy operations take a vector at a time). Measured on
#: 2 cores: 11,000 elements 0.4 s, 41,000 1.5 s, 101,000 4.1 s of generation.
MAX_FUSED_ELEMENTS = 20_000


class CodeTooLarge(RuntimeError):
    """The plan's signals have more elements than `MAX_FUSED_ELEMENTS`: run it interpreted."""


def check_size(plan: Plan) -> None:
    """Raise `CodeTooLarge` if `plan` is too wide for generated code (see `MAX_FUSED_ELEMENTS`)."""
    elements = sum(s.size for s in plan.signals)
    if elements > MAX_FUSED_ELEMENTS:
        raise CodeTooLarge(f"the diagram's signals have {elements:,} elements; fused code (one line per "
                           f"element) is generated up to {MAX_FUSED_ELEMENTS:,}")
