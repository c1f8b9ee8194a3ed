"""Backends layer: the interpreter, fused and numba backends behind one protocol, and the one
run driver (chunks, checks, faults, recording).

`start(plan)` is the way in for an embedding program: it gives the fastest backend that runs
the plan, with the same results as the reference interpreter (docs/semantics.md#backends).
"""
from __future__ import annotations

import warnings
from typing import Any

#: The backends by the names the command line's ``--backend`` takes.
BACKENDS = ("fused", "numba", "interpreted")


def start(plan: Any, backend: str = "fused") -> Any:
    """A simulation of `plan` at t = 0 on `backend`:

    - ``"fused"`` (the default): generated straight-line code, `FusedSimulation`; a plan too
      wide for generated code (`CodeTooLarge`) runs on the interpreter instead, with a warning;
    - ``"numba"``: `NumbaSimulation` (the ``fast`` extra; one instance);
    - ``"interpreted"``: `Simulation`, the reference interpreter (numpy, block by block).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, not {backend!r}")
    if backend == "numba":
        from .numba_backend import NumbaSimulation
        return NumbaSimulation(plan)
    if backend == "fused":
        from ..plan.codegen import CodeTooLarge
        from .fused import FusedSimulation
        try:
            return FusedSimulation(plan)
        except CodeTooLarge as exc:
            warnings.warn(f"{exc}: running the interpreter", stacklevel=2)
    from .simulation import Simulation
    return Simulation(plan)
