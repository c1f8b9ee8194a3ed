"""Backends layer: the interpreter, fused and numba backends behind one protocol, and the one
run driver (chunks, checks, faults, recording).

`start(plan)` is the way in for an embedding program: it gives the fastest backend that runs
the plan, with the same results as the reference interpreter (docs/semantics.md#backends).
"""
from __future__ import annotations

import warnings
from typing import Any

#: The backends by the names ``blockrun run --backend`` takes (``auto`` is its default).
BACKENDS = ("auto", "fused", "numba", "c", "interpreted")
#: The environment variable that sets ``blockrun run``'s backend when --backend is not given.
ENV = "BLOCKRUN_BACKEND"


def start(plan: Any, backend: str = "fused") -> Any:
    """A simulation of `plan` at t = 0 on `backend`:

    - ``"fused"`` (the default): generated straight-line code, `FusedSimulation`; a plan too
      wide for generated code (`CodeTooLarge`) runs on the interpreter instead, with a warning;
    - ``"auto"``: ``"c"`` when a C compiler is found and every block has C code (the fused
      scalar code's numbers, bit for bit; a batch's instances each as run alone), else
      ``"fused"`` (`blockrun.engine.backends.auto`; a C build that fails warns and runs fused);
    - ``"numba"``: `NumbaSimulation` (the ``fast`` extra);
    - ``"c"``: `CSimulation`, the fused code as C built by the system compiler;
    - ``"interpreted"``: `Simulation`, the reference interpreter (numpy, block by block).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, not {backend!r}")
    if backend == "auto":
        from .auto import c_simulation
        sim = c_simulation(plan, warn=lambda message: warnings.warn(message, stacklevel=3))
        if sim is not None:
            return sim
        backend = "fused"
    if backend == "numba":
        from .numba_backend import NumbaSimulation
        return NumbaSimulation(plan)
    if backend == "c":
        from .c_backend import CSimulation
        return CSimulation(plan)
    if backend == "fused":
        from ..plan.sizecheck import CodeTooLarge
        from .fused import FusedSimulation
        try:
            return FusedSimulation(plan)
        except CodeTooLarge as exc:
            warnings.warn(f"{exc}: running the interpreter", stacklevel=2)
    from .simulation import Simulation
    return Simulation(plan)
