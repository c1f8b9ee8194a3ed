"""`CSimulation` (``--backend c``): the fused step code as C, compiled by the system compiler.

The C (`blockrun.engine.plan.ccode`) is the fused backend's scalar code translated operation
by operation, compiled with ``cc -O2`` and no fast-math (`blockrun.engine.backends.ccompile`),
so its results are the fused backend's, bit for bit where the C library's math functions are
those Python calls (they are the same functions). The state lives in float64 arrays as the
numba backend keeps it, and the library is called through ctypes: one call per chunk of
steps (`run_chunk`), so a run does no Python work per step. Runs, faults and ``on_fault`` are
the run driver's, as for numba: a chunk with a NaN or Inf is replayed and the faulty step
done by the reference interpreter.

The library is built once per generated source and compiler, into
``$XDG_CACHE_HOME/blockrun/c/br_<sha256>.so`` (default ``~/.cache/blockrun/c``), keyed by the
SHA-256 of the C source and the compiler's identity; the folder is used only if private
(`blockrun.engine.backends.cachedir`: yours, mode 0700, no symlink), and a library file is
loaded only if it is a regular file of yours not writable by others. Otherwise the library
is built in a fresh private temporary folder, removed after loading, and a `CacheWarning`
says once why.

Only diagrams whose every block has C code can run (`CUnavailable` names the others). A batch
(N > 1) runs each instance on the same scalar C, one after another (`run_batch`), the params
that differ between instances read from the instance's row of P (engine/plan/ccode.py):
instance i gives what it gives run alone, bit for bit, whatever the batch or chunk. The
generated code can come from elsewhere (`compile_c(plan, code=...)`: the compile cache keeps
it, engine/backends/compilecache.py), so that a run of an unchanged diagram imports no C
generator; the library is still looked up by the SHA-256 of that source and the
compiler's identity, and loaded only from a private folder as above.
"""
from __future__ import annotations

import contextlib
import ctypes
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .cachedir import NotPrivate
from .ccompile import identity
from .clibrary import default_cache_dir, load_library
from .numba_backend import BackendUnavailable, NumbaSimulation
from ..plan.plan import Plan

_ARRAY = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")


@dataclass(frozen=True)
class CLibrary:
    """A plan's compiled C, with numba's call shapes (`NumbaSimulation` steps either); `code` is
    its `CCode` (engine/plan/ccode.py) or an object with the same attributes (the compile cache's)."""

    code: Any
    lib: ctypes.CDLL
    step: Callable
    observe: Callable
    run_chunk: Callable
    run_batch: Callable | None = None       # a batch (N > 1): run_chunk of every instance
    observe_batch: Callable | None = None

    def __getattr__(self, name: str):  # the layout: n_xd, host_slices, sig_offsets, width, ...
        return getattr(object.__getattribute__(self, "code"), name)


def c_code(plan: Plan) -> Any:
    """The plan's generated C (a `CCode`), or a str saying why there is none (blocks without C
    code, signals wider than the generator takes): what the compile cache keeps."""
    from ..plan.ccode import CUnavailable, generate_c
    from ..plan.sizecheck import CodeTooLarge
    try:
        return generate_c(plan)
    except CUnavailable as exc:
        return f"the C backend cannot run diagram {plan.name!r}: {exc}"
    except CodeTooLarge as exc:
        return str(exc)


def compile_c(plan: Plan, directory: Path | None = None, code: Any = None) -> CLibrary:
    """Build (or load from the cache) the C library of `plan` from its generated `code` (a
    `CCode` or the compile cache's copy; None: generate it now; a str: why there is none).
    Raises `BackendUnavailable` (no C code for a block, no compiler, a build or a load
    that failed), or `CodeTooLarge` when generating it now."""
    from .ccompile import CompilerUnavailable
    if isinstance(code, str):
        raise BackendUnavailable(code)
    if code is None:
        from ..plan.ccode import CUnavailable, generate_c
        try:
            code = generate_c(plan)
        except CUnavailable as exc:
            raise BackendUnavailable(f"the C backend cannot run diagram {plan.name!r}: {exc}",
                                     blocks=exc.blocks) from None
    try:
        key = hashlib.sha256((code.source + "\0" + identity()).encode()).hexdigest()
        lib = load_library(code.source, key, directory)
    except CompilerUnavailable as exc:
        raise BackendUnavailable(f"the C backend cannot build diagram {plan.name!r}: {exc}") from None
    except OSError as exc:  # the built library does not load (e.g. a folder mounted noexec)
        raise BackendUnavailable(f"the C backend cannot load the library of diagram {plan.name!r}: {exc}") from None
    p = code.prefix
    step = getattr(lib, f"{p}step")
    step.argtypes = [ctypes.c_double, ctypes.c_int64] + [_ARRAY] * 6
    step.restype = None
    c_observe = getattr(lib, f"{p}observe")
    c_observe.argtypes = [ctypes.c_double, ctypes.c_int64] + [_ARRAY] * 6
    c_observe.restype = None
    no_params = np.zeros(1)  # P: every param is a literal of the code
    chunk = getattr(lib, f"{p}run_chunk")
    chunk.argtypes = [ctypes.c_int64, ctypes.c_int64, ctypes.c_double] + [_ARRAY] * 6 + [ctypes.c_int64] * 2
    chunk.restype = ctypes.c_int64

    def run_chunk(k0: int, k1: int, dt: float, X, XD, H, HOST, rows: np.ndarray, every: int) -> int:
        return chunk(k0, k1, dt, X, XD, H, HOST, no_params, rows, rows.shape[0], every)

    def observe(t: float, k: int, X, XD, H, HOST, S) -> None:
        c_observe(t, k, X, XD, H, HOST, no_params, S)
    if not getattr(code, "columns", ()):
        return CLibrary(code, lib, step, observe, run_chunk)
    batch = getattr(lib, f"{p}run_batch")
    batch.argtypes = ([ctypes.c_int64] * 3 + [ctypes.c_double] + [_ARRAY] * 5 + [ctypes.c_int64, _ARRAY]
                      + [ctypes.c_int64] * 2)
    batch.restype = ctypes.c_int64
    c_observe_batch = getattr(lib, f"{p}observe_batch")
    c_observe_batch.argtypes = ([ctypes.c_int64, ctypes.c_double, ctypes.c_int64] + [_ARRAY] * 5
                                + [ctypes.c_int64, _ARRAY])
    c_observe_batch.restype = None

    def run_batch(k0: int, k1: int, dt: float, X, XD, H, HOST, rows: np.ndarray, every: int, P) -> int:
        return batch(X.shape[0], k0, k1, dt, X, XD, H, HOST, P, P.shape[1], rows, rows.shape[1], every)

    def observe_batch(t: float, k: int, X, XD, H, HOST, S, P) -> None:
        c_observe_batch(X.shape[0], t, k, X, XD, H, HOST, P, P.shape[1], S)
    return CLibrary(code, lib, step, observe, run_chunk, run_batch, observe_batch)


class CSimulation(NumbaSimulation):
    """Steps a `Plan` with its compiled C. API as `Simulation`; the arrays, chunks and protocol
    are the numba backend's. A batch runs its instances one after another on this thread."""

    backend = "c"

    def _threads(self) -> Any:
        return contextlib.nullcontext()  # numba's thread count: nothing to set for C

    def __init__(self, plan: Plan, code: CLibrary | None = None, *, cache_dir: Path | None = None,
                 c_code: Any = None) -> None:
        """`code`: the built library; else it is built from `c_code` (as for `compile_c`)."""
        super().__init__(plan, code or compile_c(plan, cache_dir, c_code))


__all__ = ["CSimulation", "CLibrary", "c_code", "compile_c", "default_cache_dir", "NotPrivate"]
