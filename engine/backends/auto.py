"""The ``auto`` backend, ``blockrun run``'s default: the C backend where it gives the fused
backend's numbers, the fused backend otherwise.

The C backend runs the fused backend's scalar code translated to C, bit for bit the fused
results on every shipped diagram (tests/fmi/test_c_backend.py), well under 1 us per step
where fused Python takes about 20. ``auto`` picks it when

- a C compiler is found (``$CC`` or ``cc`` on PATH: `may_use_c`), and
- every block has C code (`c_code` gives the code, or why there is none);

a batch (N > 1) runs each instance on that scalar C code, so instance i of a batch gives, bit for
bit, what instance i run alone gives (the fused backend's *batch* code computes with numpy over
the instances and may differ from it in the last bit: docs/semantics.md#backends);

otherwise it runs what ``--backend fused`` runs (the interpreter when the signals are too
wide for generated code). The choice depends on the plan and the environment only, and is
made once before the first step. A C library that cannot be built or loaded (the compiler
fails, the cache folder is mounted noexec) is not a choice but a failure: `c_simulation`
says why in one line and the fused backend runs instead.
"""
from __future__ import annotations

from typing import Any, Callable

from .ccompile import CompilerUnavailable, compiler


def may_use_c() -> bool:
    """True when ``auto`` may pick C: a compiler on PATH (whether every block has C code is
    known once the code is generated)."""
    try:
        compiler()
    except CompilerUnavailable:
        return False
    return True


def c_simulation(plan: Any, c_code: Any = None, *, warn: Callable[[str], None]) -> Any:
    """``auto``'s `CSimulation` of `plan`, or None where the fused backend runs instead.

    `c_code` is the plan's generated C (`CCode` or the compile cache's copy), a str saying why
    there is none, or None to generate it here. A build or load that fails calls `warn` with
    one line naming why, and gives None."""
    if not may_use_c():
        return None
    from .c_backend import CSimulation, c_code as generate
    from .numba_backend import BackendUnavailable
    code = generate(plan) if c_code is None else c_code
    if isinstance(code, str):
        return None  # no C code for a block, or too wide: the fused backend's diagram
    try:
        return CSimulation(plan, c_code=code)
    except BackendUnavailable as exc:
        first = str(exc).strip().splitlines()[0].rstrip(": ") if str(exc).strip() else type(exc).__name__
        warn(f"--backend auto: {first}; running the fused backend instead")
        return None
