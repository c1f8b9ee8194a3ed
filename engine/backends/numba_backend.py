"""`NumbaSimulation`: the fused scalar step code compiled to machine code with numba.

The optional ``fast`` extra. `blockrun.engine.backends.numbagen` writes the plan's step code as
a module numba compiles in nopython mode (state in float64 arrays updated in place, a compiled
loop over a chunk of steps); `blockrun.engine.backends.numbacache` compiles it, with numba's
machine code cached on disk in a private folder (or in memory, after a `CacheWarning`).

Numeric faults: compiled with ``error_model="numpy"``, math functions and divisions give
NaN/Inf instead of raising. Runs, faults and ``on_fault`` are the run driver's
(`blockrun.engine.backends.driver`): after each chunk the recorded rows and the state are checked; a
chunk with a NaN or Inf is replayed step by step and the faulty step done on the reference
interpreter, which reports the fault exactly as it would have.

Batches (N > 1): every instance runs the same compiled scalar code on its own row of the
state arrays, the instances spread over the available cores (numba's threads, ``prange``;
`NumbaSimulation(threads=...)` or ``NUMBA_NUM_THREADS`` sets how many): each instance is
stepped alone, so the results are the same whatever the number of threads.

Only diagrams whose every block has generated code can be compiled (numba cannot call the
blocks' numpy methods): otherwise, or without numba installed, `NumbaSimulation` raises
`BackendUnavailable`, naming the blocks.

numba is imported only when a `NumbaSimulation` is created.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Sequence

import numpy as np

from ..model.dtypes import NUMPY_DTYPES
from ..plan.plan import Plan  # not ..plan.compiler: a cached run imports no compiler (YAML)
from ..plan.layout import State, initial_state
from . import driver
from .simulation import Simulation, signal_id

_DTYPES = NUMPY_DTYPES


class BackendUnavailable(RuntimeError):
    """The numba backend cannot run this plan (what is missing is in the message)."""

    def __init__(self, message: str, blocks: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.blocks = tuple(blocks)


@dataclass(frozen=True)
class NumbaCode:
    """A compiled numba module for one plan, and the layout of its arrays."""

    source: str
    path: Path | None       # its file in the cache folder; None: compiled in memory (no disk cache)
    sha256: str
    step: Callable
    observe: Callable
    run_chunk: Callable
    run_batch: Callable | None      # run_chunk of every instance of a batch, in parallel (N > 1)
    observe_batch: Callable | None
    columns: tuple          # (CF, CU): every instance's parameters that differ in the batch
    n_xd: int
    n_held: int
    n_sig: int
    width: int              # recorded cells per row
    host_slices: dict
    xd_slices: dict
    held: dict              # signal id -> offset of its cells in H
    sig_offsets: dict       # signal id -> offset of its cells in observe's S
    batch: bool = False     # always scalar code (as FusedCode.batch), run per instance


_MODULES: dict[str, ModuleType] = {}


@dataclass
class NumbaSource:
    """A plan's generated numba module before numba compiles it (what the compile cache keeps):
    the source and its SHA-256, and the layout of its arrays (fields of `NumbaCode` by the same
    names)."""

    source: str
    sha256: str
    columns: tuple          # (CF, CU), as NumbaCode.columns
    n_xd: int
    n_held: int
    n_sig: int
    width: int
    host_slices: dict
    xd_slices: dict
    held: dict
    sig_offsets: dict


def numba_source(plan: Plan) -> NumbaSource:
    """Generate the numba module of `plan` (numba itself is not needed for this): raises
    `BackendUnavailable` naming the blocks without generated code, or `CodeTooLarge`."""
    from ..plan.sizecheck import check_size  # (here: a C run, which is this class too, generates nothing)
    from .numbagen import NumbaGenerator
    check_size(plan)
    gen = NumbaGenerator(plan)
    source = gen.generate_module()
    if gen.unsupported:
        listed = ", ".join(f"{path} ({what})" for path, what in gen.unsupported.items())
        why = "; ".join(sorted({f"{nd.type}: {nd.block.untraced_reason(nd.p)}" for nd in plan.nodes
                                if nd.path in gen.unsupported and nd.block.untraced_reason(nd.p)}))
        raise BackendUnavailable(
            f"the numba backend cannot compile diagram {plan.name!r}: no generated code for "
            f"{listed}" + (f" ({why})" if why else ""), blocks=list(gen.unsupported))
    return NumbaSource(source, hashlib.sha256(source.encode()).hexdigest(), gen.columns(), gen.n_xd, gen.n_held,
                       gen.n_sig, len(gen.record_cells()), dict(gen.host_slices), dict(gen.xd_slices),
                       dict(gen.held), dict(gen.sig_offsets))


def compile_numba(plan: Plan, directory: Path | None = None, source: NumbaSource | None = None) -> NumbaCode:
    """Compile the numba module of `plan` (`source`: its `numba_source`, generated here when not
    given, e.g. by the compile cache; raises `BackendUnavailable`, or `CodeTooLarge` for signals
    wider than the fused generator takes), with numba's disk cache in `directory` or the
    default cache folder if private (see `numbacache.place`), in memory otherwise."""
    from ..plan.sizecheck import check_size
    from .numbacache import exec_module, place
    check_size(plan)
    try:
        import numba  # noqa: F401  (the optional `fast` extra)
    except ImportError:
        raise BackendUnavailable("the numba backend needs numba: pip install 'blockrun[fast]'") from None
    from numba.core.errors import NumbaError

    src = source if source is not None else numba_source(plan)  # (a cached one: its hash checked on reading)
    sha = src.sha256
    module = _MODULES.get(sha)
    if module is None:
        path, njit = place(directory, sha, src.source)
        try:
            module = exec_module(src.source, sha, path, njit)
        except NumbaError as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            where = path if path is not None else "in memory"
            raise BackendUnavailable(f"numba cannot compile the code of diagram {plan.name!r} ({where}): "
                                     f"{first}") from exc
        _MODULES[sha] = module
    file = getattr(module, "__file__", None)
    return NumbaCode(**vars(src), path=Path(file) if file else None, step=module.step, observe=module.observe,
                     run_chunk=module.run_chunk, run_batch=getattr(module, "run_batch", None),
                     observe_batch=getattr(module, "observe_batch", None))


# -- the simulation ------------------------------------------------------------------------------------


class NumbaSimulation(driver.Driven):
    """Steps a `Plan` with numba-compiled fused code. API as `Simulation`; a batch (N > 1) runs
    its instances in parallel on `threads` threads (default: numba's, i.e. the available cores)."""

    backend = "numba"

    #: Steps per compiled chunk: between chunks, the rows and state are checked for NaN/Inf,
    #: `progress` is called and an interrupt (Ctrl-C) can take effect. A batch takes fewer (its
    #: chunk's table of rows stays under `CHUNK_BYTES`).
    CHUNK = 10_000
    CHUNK_BYTES = 1 << 27

    def __init__(self, plan: Plan, code: NumbaCode | None = None, *, cache_dir: Path | None = None,
                 threads: int | None = None) -> None:
        self.plan = plan
        self.code = code or compile_numba(plan, cache_dir)
        self.threads = threads
        if plan.n > 1:
            self.CHUNK = max(100, min(self.CHUNK, self.CHUNK_BYTES // (8 * plan.n * max(1, self.code.width))))
        self._no_rows = np.zeros((plan.n, 0, self.code.width))  # step(): nothing recorded
        idx: list[int] = []
        for _, sid in plan.record:
            a = self.code.sig_offsets[sid]
            idx += range(a, a + plan.signals[sid].size)
        self._record_index = np.array(idx, dtype=np.intp)
        self._bulk: dict[tuple, np.ndarray] = {}   # signals(names): their cells in the signal array
        self.reset()

    # -- state ----------------------------------------------------------------------------------------

    def reset(self) -> None:
        self.set_state(initial_state(self.plan))

    @property
    def t(self) -> float:
        return self.k * self.plan.dt

    @property
    def x(self) -> np.ndarray:
        return self.X.copy()

    def reference(self) -> Simulation:
        """A reference interpreter of the same plan (the backend protocol, driver.py)."""
        return Simulation(self.plan)

    def snapshot(self) -> tuple:
        return (self.k, self.X.copy(), self.XD.copy(), self.H.copy(), self.HOST.copy())

    def restore(self, snap: tuple) -> None:
        k, X, XD, H, HOST = snap
        self.k = k
        self.X, self.XD, self.H, self.HOST = X.copy(), XD.copy(), H.copy(), HOST.copy()
        self._S = None

    # -- host I/O -------------------------------------------------------------------------------------

    def set_input(self, name: str, value: Any) -> None:
        h = self.plan.inports.get(name)
        if (h is not None and h.dtype == "float" and not h.shape and isinstance(value, (int, float))
                and self.plan.n == 1):
            self.HOST[0, self.code.host_slices[name][0]] = value  # a host loop's case, without broadcasting
            self._S = None
            return
        arr = self.plan.host_value(name, value)
        a, b = self.code.host_slices[name]
        self._S = None
        self.HOST[:, a:b] = arr.reshape(self.plan.n, -1)

    def _signals(self) -> np.ndarray:
        """Every signal's cells at the current step, (N, n_sig)."""
        if self._S is None:
            code = self.code
            S = np.empty((self.plan.n, code.n_sig))
            if self.plan.n == 1:
                code.observe(self.t, self.k, self.X[0], self.XD[0], self.H[0], self.HOST[0], S[0])
            else:
                with self._threads():
                    code.observe_batch(self.t, self.k, self.X, self.XD, self.H, self.HOST, S, *code.columns)
            self._S = S
        return self._S

    def _value(self, sid: int) -> Any:
        s = self.plan.signals[sid]
        a = self.code.sig_offsets[sid]
        dtype = _DTYPES.get(s.dtype, np.float64)
        if self.plan.n > 1:
            return self._signals()[:, a:a + s.size].astype(dtype).reshape((self.plan.n, *s.shape))
        if not s.shape:
            return dtype(self._signals()[0, a])
        return self._signals()[0, a:a + s.size].astype(dtype).reshape(s.shape)

    def output(self, name: str) -> Any:
        """Value of a top-level Outport, or of a `record` column, at the current time (without
        the batch axis when N = 1)."""
        return self._value(self.plan.outport_id(name))

    def signal(self, name: str) -> Any:
        """Value of any signal ('block.port' or 'block') at the current time."""
        return self._value(self.plan.signal_id(name))

    def signals(self, names: Sequence[str]) -> np.ndarray:
        """Several signals ('block.port', or Outport / record names) at once, each flattened,
        side by side as floats: shape (width,) for one instance, (N, width) for a batch."""
        key = tuple(names)
        index = self._bulk.get(key)
        if index is None:
            spans = [(self.code.sig_offsets[sid], self.plan.signals[sid].size)
                     for sid in (signal_id(self.plan, name) for name in key)]
            index = self._bulk[key] = np.array([a + j for a, size in spans for j in range(size)], dtype=np.intp)
        values = self._signals()[:, index].astype(float)
        return values[0] if self.plan.n == 1 else values

    # -- the backend protocol (driver.py) ---------------------------------------------------------------

    def _threads(self) -> Any:
        """A context in which numba's parallel loops use `threads` threads (if set)."""
        import numba
        return _Threads(numba, self.threads)

    def advance(self, stop: int, every: int, rows: list) -> None:
        k0 = self.k
        if stop <= k0:
            return
        code, n = self.code, self.plan.n
        if every > 0:
            first = k0 + (-k0) % every
            table = np.empty((n, max(0, (stop - 1 - first) // every + 1), code.width))
        else:
            table, every = self._no_rows, 0
        snap = self.snapshot()
        appended = False
        try:
            if n == 1:
                code.run_chunk(k0, stop, self.plan.dt, self.X[0], self.XD[0], self.H[0], self.HOST[0],
                               table[0], every)
            else:
                with self._threads():
                    code.run_batch(k0, stop, self.plan.dt, self.X, self.XD, self.H, self.HOST, table, every,
                                   *code.columns)
            self.k, self._S = stop, None
            if every:
                rows.append(table)
                appended = True
        except BaseException:  # an interrupt (it takes effect when the chunk returns):
            self.restore(snap)  # back to the chunk's start, the step after the last row kept
            if appended:
                rows.pop()
            raise

    def table(self, rows: list) -> np.ndarray:
        """The chunks' (N, rows, width) tables as one (rows, N, width) view."""
        if not rows:
            return np.zeros((0, self.plan.n, self.code.width))
        table = rows[0] if len(rows) == 1 else np.concatenate(rows, axis=1)
        return table.transpose(1, 0, 2)

    def record_row(self) -> np.ndarray:
        return self._signals()[:, self._record_index]

    def state_finite(self) -> bool:
        return bool(np.isfinite(self.X).all())

    def get_state(self) -> State:
        return self.plan.layout.state(self.k, self.X.T, self.XD.T, self.H.T, self.HOST.T)

    def set_state(self, state: State) -> None:
        x, xd, held, host = self.plan.layout.columns(state)
        n = self.plan.n

        def floats(columns: list) -> np.ndarray:
            if not columns:
                return np.zeros((n, 0))
            return np.ascontiguousarray(np.stack([np.asarray(c, dtype=np.float64) for c in columns], axis=1))
        self.k = state.k
        self.X, self.XD, self.H, self.HOST = floats(x), floats(xd), floats(held), floats(host)
        self._S = None


class _Threads:
    """``with``: numba's parallel loops on `threads` threads, then as before (None: unchanged)."""

    def __init__(self, numba: ModuleType, threads: int | None) -> None:
        self.numba, self.threads, self.before = numba, threads, None

    def __enter__(self) -> None:
        if self.threads is not None:
            self.before = self.numba.get_num_threads()
            self.numba.set_num_threads(max(1, min(int(self.threads), self.numba.config.NUMBA_NUM_THREADS)))

    def __exit__(self, *exc: Any) -> None:
        if self.before is not None:
            self.numba.set_num_threads(self.before)
