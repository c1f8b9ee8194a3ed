"""`NumbaSimulation`: the fused scalar step code compiled to machine code with numba.

The optional ``fast`` extra. The generator of `blockrun.engine.plan.codegen` writes the same
straight-line scalar code as for `FusedSimulation`, changed so that numba compiles it in
nopython mode: the state lives in float64 arrays (X continuous, XD discrete, H held outputs
of sampled blocks, HOST host inputs) updated in place; the recorded signals of a step are
written into a row of a preallocated float64 table; a compiled loop
``run_chunk(k0, k1, dt, X, XD, H, HOST, rows, every)`` steps k0..k1-1, so that a run does
no Python work per step; and the few constructs numba types differently are rewritten
(`_numba_line`). Bool signals are stored as 0.0/1.0 in those arrays.

The generated module is written once to ``$XDG_CACHE_HOME/blockrun/numba/br_<sha256>.py``
(default ``~/.cache/blockrun/numba``), and numba's on-disk cache of its machine code goes to
the ``__pycache__`` folder beside it, so that a second process is spared the compile time.
The folder is used only if it is private (`blockrun.engine.backends.cachedir`: yours, mode 0700, no
symlink, no folder on the way writable by others); the module is always compiled from the
code generated here, never from what a cache file holds. Otherwise numba compiles in memory
and a `CacheWarning` says once which folder, why and how to fix it.

Numeric faults: compiled with ``error_model="numpy"``, math functions and divisions give
NaN/Inf instead of raising. Runs, faults and ``on_fault`` are the run driver's
(`blockrun.engine.backends.driver`): after each chunk the recorded rows and the state are checked; a
chunk with a NaN or Inf is replayed step by step and the faulty step done on the reference
interpreter, which reports the fault exactly as it would have.

Only diagrams whose every block has generated code can be compiled (numba cannot call the
blocks' numpy methods): otherwise, and for batches (N > 1) or without numba installed,
`NumbaSimulation` raises `BackendUnavailable`, naming the blocks.

numba is imported only when a `NumbaSimulation` is created.
"""
from __future__ import annotations

import functools
import hashlib
import linecache
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Sequence

import numpy as np

from ..model.block import NUMPY_DTYPES
from .cachedir import NotPrivate, cache_home, private_cache_dir, private_dir, untrusted_file, warn_not_used, warn_once
from . import driver
from .simulation import Simulation
from ..plan.codegen import _Generator, check_size
from ..plan.compiler import Node, Plan
from ..plan.layout import State, initial_state
from ..output.recording import Recording
from ..model.structural import Inport

_DTYPES = NUMPY_DTYPES
_VEC = "float64[::1]"
_STEP_SIG = f"void(float64, int64, {_VEC}, {_VEC}, {_VEC}, {_VEC}, {_VEC})"
_CHUNK_SIG = f"int64(int64, int64, float64, {_VEC}, {_VEC}, {_VEC}, {_VEC}, float64[:, ::1], int64)"


class BackendUnavailable(RuntimeError):
    """The numba backend cannot run this plan (what is missing is in the message)."""

    def __init__(self, message: str, blocks: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.blocks = tuple(blocks)


# -- code generation --------------------------------------------------------------------------------


def _numba_line(code: str) -> list[str]:
    """One line of the scalar fused code, rewritten where numba's nopython mode differs:
    math.floor/math.ceil convert to an int64 in numba, which is garbage for NaN, Inf and
    |x| >= 2**63 (Python gives an exact int, or raises): use np.floor/np.ceil, the same value
    as a float."""
    return [code.replace("math.floor(", "np.floor(").replace("math.ceil(", "np.ceil(")]


class _NumbaGenerator(_Generator):
    """The scalar generator, writing array-indexed state and row writes instead of tuples."""

    uint64_typed = True  # uint64 literals and casts as np.uint64 (engine/plan/tracegen.py)

    def __init__(self, plan: Plan) -> None:
        super().__init__(plan, batch=False)
        self.unsupported: dict[str, str] = {}   # block path -> "Type (what, ...)"
        self._missing: dict[str, list[str]] = {}
        self.sig_offsets: dict[int, int] = {}
        pos = 0
        for s in plan.signals:
            self.sig_offsets[s.id] = pos
            pos += s.size
        self.n_sig = pos

    @staticmethod
    def _typed(cell: str, dtype: str) -> str:
        """A float64 array element read back as a cell of the signal's dtype."""
        if dtype == "bool":
            return f"({cell} != 0.0)"
        if dtype == "int":
            return f"int({cell})"
        return cell

    def emit(self, code: str) -> None:
        """Write a line, made compilable by numba (see `_numba_line`)."""
        for line in _numba_line(code):
            super().emit(line)

    def _missing_emitter(self, nd: Node, what: str) -> None:
        whats = self._missing.setdefault(nd.path, [])
        if what not in whats:
            whats.append(what)
        self.unsupported[nd.path] = f"{nd.type} ({', '.join(whats)})"

    def emit_call(self, nd: Node, what: str, x_names: Sequence[str], t: str) -> dict[str, list[str]]:
        if nd.kind == "host" and what == "output":
            h = self.plan.inports.get(nd.path)
            if isinstance(nd.block, Inport) and h is not None:
                a, b = self.host_slices[nd.path]
                return {"out0": [self._typed(f"HOST[{j}]", h.dtype) for j in range(a, b)]}
            # another host-driven block (a Joystick with source 'input'): its output traced on
            # the host's cells
            derived = self.block_code(nd, what, x_names, t)
            if derived is not None:
                return derived
            self._missing_emitter(nd, "host input")
            return self._placeholder(nd, what, x_names)
        derived = self.block_code(nd, what, x_names, t)
        if derived is not None:
            return derived
        self._missing_emitter(nd, what)
        return self._placeholder(nd, what, x_names)

    def _placeholder(self, nd: Node, what: str, x_names: Sequence[str]) -> dict[str, list[str]]:
        """Cells standing in for a block without an emitter (the code is never compiled)."""
        if what == "output":
            return {f"out{j}": ["_nan"] * self.plan.signals[sid].size for j, sid in enumerate(nd.outs)}
        if what == "project":
            return {"project": list(x_names)}
        return {"dx" if what == "derivative" else "xd": ["_nan"]}

    def held_read(self, sid: int, j: int) -> str:
        # held outputs are stored as floats: read them back with the signal's dtype
        return self._typed(f"H[{self.held[sid] + j}]", self.plan.signals[sid].dtype)

    def _header(self, xs: Sequence[str]) -> None:
        self.lines = []
        self.indent = 1
        for i, name in enumerate(xs):
            self.emit(f"{name} = X[{i}]")

    def generate_module(self) -> str:
        """Source of a module defining the compiled `step`, `observe` and `run_chunk`."""
        plan = self.plan
        nx = plan.nx
        xs = [f"x{i}" for i in range(nx)]
        record_sids = {sid for _, sid in plan.record}
        held = {sid for nd in plan.major if nd.period > 1 for sid in nd.outs}
        live_step = self.live(record_sids | held | self.state_sinks() | self.update_sinks())
        live_minor = self.live(self.state_sinks(), continuous_only=True)

        # step: outputs at t_k, the recorded row into R, discrete updates, the solver stages
        self._header(xs)
        self.major_pass(xs, live_step)
        for j, cell in enumerate(self.record_cells()):
            self.emit(f"R[{j}] = {cell}")
        new = self.emit_updates_and_stages(xs, live_minor)
        for i, name in enumerate(new or ()):
            self.emit(f"X[{i}] = {name}")
        self.emit("return")
        step = "\n".join(self.lines)

        # observe: every signal at t_k, into S
        self._header(xs)
        self.major_pass(xs)
        for s in plan.signals:
            for j, name in enumerate(self.sig_names[s.id]):
                self.emit(f"S[{self.sig_offsets[s.id] + j}] = {name}")
        self.emit("return")
        observe = "\n".join(self.lines)
        helpers = "".join(text + "\n\n" for text in getattr(self, "helpers", {}).values())

        return f'''# generated by blockrun for diagram {plan.name!r}, numba mode (float64 state arrays)
# _njit(signature) is numba.njit(signature, error_model="numpy") given by the loader, with
# numba's disk cache pinned to this file's __pycache__ (or no disk cache): see _jit.
import math

import numpy as np

_nan = math.nan
_inf = math.inf


{helpers}@_njit("{_STEP_SIG}")
def step(t, k, X, XD, H, HOST, R):
{step}


@_njit("{_STEP_SIG}")
def observe(t, k, X, XD, H, HOST, S):
{observe}


@_njit("{_CHUNK_SIG}")
def run_chunk(k0, k1, dt, X, XD, H, HOST, rows, every):
    """Steps k0 .. k1 - 1; rows[r] gets the recorded signals of the r-th step with
    k % every == 0 (every <= 0: record nothing). Returns the number of rows written."""
    scratch = np.empty(rows.shape[1])
    r = 0
    for k in range(k0, k1):
        t = k * dt
        if every > 0 and k % every == 0 and r < rows.shape[0]:
            step(t, k, X, XD, H, HOST, rows[r])
            r += 1
        else:
            step(t, k, X, XD, H, HOST, scratch)
    return r
'''


# -- the compiled module and its on-disk cache -------------------------------------------------------
#
# The module is compiled from its source text held here, never from what a file holds: its
# file br_<sha256>.py (in a folder `cachedir.private_dir` checked) exists for numba, whose disk
# cache (index and machine code, both pickles) lives in the __pycache__ folder beside it and
# is keyed on it. numba's own search for a cache folder (NUMBA_CACHE_DIR, a user-wide
# ~/.cache/numba, ...) is bypassed: `_cache_class` pins it to that __pycache__, whose files
# for this module are checked before numba may read them. Without a private folder, numba
# compiles in memory and nothing is read from or written to disk.

_WITHOUT = ("numba compiles in memory instead (each process compiles again; nothing is read from or "
            "written to disk)")


def default_cache_dir() -> Path:
    """Where generated modules and numba's cache live: $XDG_CACHE_HOME/blockrun/numba (default
    ~/.cache/blockrun/numba; used only if private, see `blockrun.engine.backends.cachedir`)."""
    return cache_home() / "blockrun" / "numba"


@dataclass(frozen=True)
class NumbaCode:
    """A compiled numba module for one plan, and the layout of its arrays."""

    source: str
    path: Path | None       # its file in the cache folder; None: compiled in memory (no disk cache)
    sha256: str
    step: Callable
    observe: Callable
    run_chunk: Callable
    n_xd: int
    n_held: int
    n_sig: int
    width: int              # recorded cells per row
    host_slices: dict
    xd_slices: dict
    held: dict              # signal id -> offset of its cells in H
    sig_offsets: dict       # signal id -> offset of its cells in observe's S
    batch: bool = False     # always scalar code (as FusedCode.batch)


_MODULES: dict[str, ModuleType] = {}


def _holds(path: Path, sha: str, size: int) -> bool:
    """Whether `path` (``br_<sha>.py``) is the module we generated: a regular file of ours,
    not a symlink, not writable by others, of `size` bytes whose SHA-256 is the `sha` in its
    name."""
    if untrusted_file(path) is not None or not path.exists():
        return False
    try:  # O_NOFOLLOW: not through a symlink; O_NONBLOCK: a FIFO would not hang the open
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return False
    with os.fdopen(fd, "rb") as f:
        content = f.read(size + 1)
    return len(content) == size and hashlib.sha256(content).hexdigest() == sha


def _write_module(directory: Path, sha: str, source: str) -> tuple[Path, bool]:
    """The module file ``br_<sha>.py`` in the private `directory`, written (atomically, mode
    0600) unless it already holds exactly `source`: rewriting an unchanged file would make
    numba's cache stale. Returns the path and whether a file that did not match was replaced."""
    path = directory / f"br_{sha}.py"
    data = source.encode()
    if _holds(path, sha, len(data)):
        return path, False
    existed = os.path.lexists(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=directory)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)  # replaces a planted file or symlink itself, never its target
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path, existed


def _pycache(directory: Path, sha: str) -> Path:
    """numba's cache folder for module `sha`: ``<directory>/__pycache__``, private, and every
    file of this module in it (``br_<sha>.*``: numba unpickles them) ours. Raises `NotPrivate`."""
    folder = private_dir(directory / "__pycache__")
    with os.scandir(folder) as entries:
        for entry in entries:
            if entry.name.startswith(f"br_{sha}."):
                why = untrusted_file(entry.path)
                if why is not None:
                    raise NotPrivate(folder, f"{why} (numba would unpickle it)")
    return folder


@functools.lru_cache(maxsize=1)
def _cache_class() -> type | None:
    """numba's `FunctionCache`, its folder fixed to the module's ``__pycache__`` (numba's
    in-tree locator without the others: NUMBA_CACHE_DIR, NUMBA_CACHE_LOCATOR_CLASSES, a
    user-wide folder). None if this numba's cache classes are not the known ones."""
    try:
        from numba.core import caching
        locator = getattr(caching, "InTreeCacheLocator", None) or getattr(caching, "_InTreeCacheLocator")
        impl_base, cache_base = caching.CompileResultCacheImpl, caching.FunctionCache
    except (ImportError, AttributeError):
        return None

    class PinnedImpl(impl_base):  # type: ignore[misc, valid-type]
        def __init__(self, py_func: Callable) -> None:
            # CacheImpl.__init__ with one locator instead of its search through several
            code = py_func.__code__
            self._lineno = code.co_firstlineno
            self._locator = locator(py_func, code.co_filename)
            modname = os.path.splitext(os.path.basename(code.co_filename))[0]
            self._filename_base = self.get_filename_base(f"{modname}.{py_func.__qualname__}",
                                                         getattr(sys, "abiflags", ""))

    class PinnedCache(cache_base):  # type: ignore[misc, valid-type]
        _impl_class = PinnedImpl

    return PinnedCache


def _jit(cache: type | None, folder: Path | None) -> Callable:
    """The module's ``_njit(signature)``: numba.njit(signature, error_model="numpy"), compiled
    at once (no other signatures later), with the disk cache `cache` in `folder` (or none)."""
    import numba

    def njit(signature: str) -> Callable:
        def compile_now(func: Callable) -> Any:
            dispatcher = numba.njit(error_model="numpy")(func)
            if cache is not None:
                pinned = cache(dispatcher.py_func)
                if pinned.cache_path == str(folder):  # what Dispatcher.enable_caching() does
                    dispatcher._cache = pinned
                else:  # a numba whose in-tree locator points elsewhere: not a checked folder
                    warn_not_used(pinned.cache_path, f"numba would keep its cache there, not in {folder}",
                                  _WITHOUT, fix="report this to blockrun with your numba version")
            dispatcher.compile(signature)
            dispatcher.disable_compile()
            return dispatcher
        return compile_now
    return njit


def _place(directory: Path | None, sha: str, source: str) -> tuple[Path | None, Callable]:
    """Where module `sha` is compiled: (its file in the private cache folder, a jit caching
    beside it), or, after one `CacheWarning` saying why, (None, a jit without disk cache)."""
    folder = private_cache_dir("numba", directory, without=_WITHOUT)
    if folder is None:
        return None, _jit(None, None)
    cache = _cache_class()
    if cache is None:
        import numba
        warn_not_used(folder, f"numba {numba.__version__} does not have the cache classes blockrun "
                              f"pins to this folder", _WITHOUT, fix="install numba 0.58 or later")
        return None, _jit(None, None)
    fix = f"delete the folder {folder} (blockrun makes it again)"
    try:
        path, replaced = _write_module(folder, sha, source)
        pycache = _pycache(folder, sha)
    except NotPrivate as exc:
        warn_not_used(folder, exc.reason, _WITHOUT, fix=fix)
        return None, _jit(None, None)
    except OSError as exc:
        warn_not_used(folder, f"cannot write {exc.filename or folder}: {exc.strerror or exc}", _WITHOUT, fix=fix)
        return None, _jit(None, None)
    if replaced:
        warn_once(f"replaced {path}: its content did not match the SHA-256 in its name (it was not run); "
                  f"blockrun compiles from the code it generates, never from what a cache file holds")
    return path, _jit(cache, pycache)


def _exec_module(source: str, sha: str, path: Path | None, njit: Callable) -> ModuleType:
    """Run `source` (the text generated here, never a file's content nor a .pyc) as a module:
    its `_njit` decorators compile, or load from the disk cache, the functions."""
    name = f"_blockrun_numba_{sha[:24]}"
    filename = str(path) if path is not None else f"<blockrun numba module br_{sha[:16]}>"
    code = compile(source, filename, "exec")  # numba keys its cache on this file name
    module = ModuleType(name)
    module.__dict__["_njit"] = njit
    if path is not None:
        module.__file__ = filename
    else:  # for tracebacks and numba's messages
        linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
    sys.modules[name] = module  # numba rebuilds a cached function's globals from it
    try:
        exec(code, module.__dict__)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


def compile_numba(plan: Plan, directory: Path | None = None) -> NumbaCode:
    """Generate and compile the numba module of `plan` (raises `BackendUnavailable`, or
    `CodeTooLarge` for signals wider than the fused generator takes), with numba's disk cache in
    `directory` or the default cache folder if private (see `_place`), in memory otherwise."""
    check_size(plan)
    if plan.n != 1:
        raise BackendUnavailable(f"the numba backend runs one instance (N = 1); this plan is a batch of "
                                 f"{plan.n}: use the fused backend for batches")
    try:
        import numba  # noqa: F401  (the optional `fast` extra)
    except ImportError:
        raise BackendUnavailable("the numba backend needs numba: pip install 'blockrun[fast]'") from None
    from numba.core.errors import NumbaError

    gen = _NumbaGenerator(plan)
    source = gen.generate_module()
    if gen.unsupported:
        listed = ", ".join(f"{path} ({what})" for path, what in gen.unsupported.items())
        why = "; ".join(sorted({f"{nd.type}: {nd.block.untraced_reason(nd.p)}" for nd in plan.nodes
                                if nd.path in gen.unsupported and nd.block.untraced_reason(nd.p)}))
        raise BackendUnavailable(
            f"the numba backend cannot compile diagram {plan.name!r}: no generated code for "
            f"{listed}" + (f" ({why})" if why else ""), blocks=list(gen.unsupported))
    sha = hashlib.sha256(source.encode()).hexdigest()
    module = _MODULES.get(sha)
    if module is None:
        path, njit = _place(directory, sha, source)
        try:
            module = _exec_module(source, sha, path, njit)
        except NumbaError as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            where = path if path is not None else "in memory"
            raise BackendUnavailable(f"numba cannot compile the code of diagram {plan.name!r} ({where}): "
                                     f"{first}") from exc
        _MODULES[sha] = module
    file = getattr(module, "__file__", None)
    return NumbaCode(source, Path(file) if file else None, sha, module.step, module.observe,
                     module.run_chunk, gen.n_xd, gen.n_held, gen.n_sig, len(gen.record_cells()),
                     dict(gen.host_slices), dict(gen.xd_slices), dict(gen.held), dict(gen.sig_offsets))


# -- the simulation ------------------------------------------------------------------------------------


class NumbaSimulation:
    """Steps a `Plan` with numba-compiled fused code. API as `Simulation` (N = 1 only)."""

    backend = "numba"

    #: Steps per compiled chunk: between chunks, the rows and state are checked for NaN/Inf,
    #: `progress` is called and an interrupt (Ctrl-C) can take effect.
    CHUNK = 10_000

    def __init__(self, plan: Plan, code: NumbaCode | None = None, *, cache_dir: Path | None = None) -> None:
        self.plan = plan
        self.code = code or compile_numba(plan, cache_dir)
        self._no_rows = np.zeros((0, self.code.width))  # step(): nothing recorded
        idx: list[int] = []
        for _, sid in plan.record:
            a = self.code.sig_offsets[sid]
            idx += range(a, a + plan.signals[sid].size)
        self._record_index = np.array(idx, dtype=np.intp)
        self.reset()

    # -- state ----------------------------------------------------------------------------------------

    def reset(self) -> None:
        self.set_state(initial_state(self.plan))

    @property
    def t(self) -> float:
        return self.k * self.plan.dt

    @property
    def x(self) -> np.ndarray:
        return self.X.reshape(1, self.plan.nx).copy()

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
        if h is not None and h.dtype == "float" and not h.shape and isinstance(value, (int, float)):
            a = self.code.host_slices[name][0]
            self.HOST[a] = value  # the common case of a host loop, without numpy's broadcasting
            self._S = None
            return
        arr = self.plan.host_value(name, value)
        a, b = self.code.host_slices[name]
        self._S = None
        self.HOST[a:b] = arr.reshape(-1)

    def _signals(self) -> np.ndarray:
        if self._S is None:
            S = np.empty(self.code.n_sig)
            self.code.observe(self.t, self.k, self.X, self.XD, self.H, self.HOST, S)
            self._S = S
        return self._S

    def _value(self, sid: int) -> Any:
        s = self.plan.signals[sid]
        a = self.code.sig_offsets[sid]
        dtype = _DTYPES.get(s.dtype, np.float64)
        if not s.shape:
            return dtype(self._signals()[a])
        return self._signals()[a:a + s.size].astype(dtype).reshape(s.shape)

    def output(self, name: str) -> Any:
        """Value of a top-level Outport, or of a `record` column, at the current time (without
        the batch axis when N = 1)."""
        return self._value(self.plan.outport_id(name))

    def signal(self, name: str) -> Any:
        return self._value(self.plan.signal_id(name))

    # -- stepping ---------------------------------------------------------------------------------------

    faults = 0                                # of the last `run` with on_fault="warn"
    first_fault: Any = None

    def step(self, n: int = 1) -> None:
        """Advance `n` steps of dt; a state that became NaN/Inf raises the located
        `SimulationFault` (checked once, after the n steps: see `Simulation.step`)."""
        driver.step(self, n)

    def check_finite(self) -> None:
        driver.check_finite(self)

    def run(self, t_end: float | None = None, *, record_every: int = 1,
            recording: Recording | None = None,
            progress: Callable[[int, int], None] | None = None,
            stop: Callable[[], bool] | None = None, on_fault: str = "stop") -> Recording:
        """Step to `t_end`, recording every `record_every` steps; API as `Simulation.run`.
        The steps run in compiled chunks of `CHUNK` (`progress` is called and `stop` polled
        after each one); faults are located by the run driver (`blockrun.engine.backends.driver`)."""
        return driver.run(self, t_end, record_every=record_every, recording=recording, progress=progress,
                          stop=stop, on_fault=on_fault)

    # -- the backend protocol (driver.py) ---------------------------------------------------------------

    def advance(self, stop: int, every: int, rows: list) -> None:
        k0 = self.k
        if stop <= k0:
            return
        code = self.code
        if every > 0:
            first = k0 + (-k0) % every
            table = np.empty((max(0, (stop - 1 - first) // every + 1), code.width))
        else:
            table, every = self._no_rows, 0
        snap = self.snapshot()
        appended = False
        try:
            code.run_chunk(k0, stop, self.plan.dt, self.X, self.XD, self.H, self.HOST, table, every)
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
        if not rows:
            return np.zeros((0, 1, self.code.width))
        table = rows[0] if len(rows) == 1 else np.concatenate(rows)
        return table.reshape(len(table), 1, self.code.width)

    def record_row(self) -> np.ndarray:
        return self._signals()[self._record_index].reshape(1, -1)

    def state_finite(self) -> bool:
        return bool(np.isfinite(self.X).all())

    def get_state(self) -> State:
        return self.plan.layout.state(self.k, self.X.reshape(-1, 1), self.XD.reshape(-1, 1),
                                      self.H.reshape(-1, 1), self.HOST.reshape(-1, 1))

    def set_state(self, state: State) -> None:
        x, xd, held, host = self.plan.layout.columns(state)

        def floats(columns: list) -> np.ndarray:
            return np.array([c[0] for c in columns], dtype=np.float64)
        self.k = state.k
        self.X, self.XD, self.H, self.HOST = floats(x), floats(xd), floats(held), floats(host)
        self._S = None
