"""The compile cache: a diagram's loaded `Diagram`, compiled `Plan` and generated code (the fused
Python; for the C and auto backends the C source; for numba the numba module's source), kept
on disk so that running an unchanged diagram again skips loading, compiling and code
generation (and the imports they need: YAML, networkx, the code generators). The C library
itself is the C backend's to find or build (engine/backends/c_backend.py: keyed by the
source's SHA-256 and the compiler).

An entry is found by a key made of everything that decides what compile produces: the
format of this cache, blockrun's, Python's and numpy's versions, the environment (sys.prefix: two
virtual environments of one checkout do not share entries), a fingerprint of the
engine's and the block library's source files (name, size, modification time: an edited
checkout misses), the diagram's path (as given and resolved) and the SHA-256 of its text,
the ``--set`` values, ``--t-end``/``--dt``/``--solver``, the limits in force and which
code is wanted (fused, C, numba; and up to what size fused code is generated). The entry itself lists the other files the diagram read (subsystem
files, by SHA-256 of their text) and the source files of the block classes it uses (by size
and modification time, for blocks from other packages); a hit re-checks all of them. Any
mismatch, or an entry that does not read back exactly, is a miss: the diagram is compiled
again and the entry rewritten. A plan with a block that declares `Block.not_cached` (the FMU
block: it reads an .fmu file) is never stored. A cached entry is never trusted beyond that.

An entry holds pickles and compiled code, so it is read only from a private folder
(`blockrun.engine.backends.cachedir`: ``$XDG_CACHE_HOME/blockrun/compile``, yours, mode 0700,
nothing on the way writable by others), only from a regular file of yours not writable by
others, and only after the SHA-256 written at its head matches what follows (a torn or
corrupted file is a miss); the fused source's own SHA-256 is checked again before its code
runs, and the C and numba sources' before they are handed to their backends. Set
``BLOCKRUN_COMPILE_CACHE=0`` to switch the cache off.
"""
from __future__ import annotations

import hashlib
import importlib
import io
import json
import marshal
import os
import pickle
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

from ..base import limits
from ..base.errors import DiagramError
from ..base.textfile import read_text
from .cachedir import private_cache_dir, untrusted_file, warn_once

ENV = "BLOCKRUN_COMPILE_CACHE"
FORMAT = 3                      # bump when what an entry holds changes
MAGIC = b"blockrun-compile-cache"
_WITHOUT = "every run loads and compiles its diagram (nothing is read from or written to disk)"
_ENGINE_DIR = Path(__file__).resolve().parent.parent


@dataclass
class Compiled:
    """What a run needs before it steps: `diagram`, `plan`, `code` (the fused code, or None
    when not asked for or too large to generate), `c` (the C code: a `CCode`, or from the cache
    a namespace with its attributes; a str saying why the plan has none; None when not asked
    for), `numba` (the numba module's `NumbaSource`; None when not asked for or when the plan
    has none: the numba backend then says why); `hit` says whether it came from the cache."""

    diagram: Any
    plan: Any
    code: Any
    hit: bool
    c: Any = None
    numba: Any = None


@dataclass
class RunDiagram:
    """What a single run needs of its `Diagram` (name, text, metrics, warnings, locations),
    without the YAML layer: unpickling it imports no YAML. The ``plots:`` section is kept as
    a pickle of its own and read only when asked for (``--plot``)."""

    name: str
    file: str
    path: Any
    source_text: str
    metrics: dict
    warnings: list
    record_loc: Any
    loc: Any
    plots_pickle: bytes

    @classmethod
    def of(cls, d: Any) -> "RunDiagram":
        return cls(d.name, d.file, d.path, d.source_text, d.metrics, d.warnings, d.record_loc, d.loc,
                   pickle.dumps(d.plots, protocol=pickle.HIGHEST_PROTOCOL))

    @property
    def plots(self) -> dict:
        return pickle.loads(self.plots_pickle)  # written by `of` into this hash-checked entry


def enabled() -> bool:
    """False when BLOCKRUN_COMPILE_CACHE is 0, off, no or false."""
    return os.environ.get(ENV, "").strip().lower() not in ("0", "off", "no", "false")


def compiled(path: str, sets: dict, options: dict, *, fused: bool, c: bool = False, numba: bool = False,
             directory: str | os.PathLike | None = None) -> Compiled:
    """The diagram at `path` loaded and compiled with the params `sets` and `options` (t_end, dt,
    solver), its fused code when `fused`, its C code when `c` (with both, the fused code only
    for a plan without C code: what ``--backend auto`` runs then) and its numba source when
    `numba`: from the cache when an entry still matches, else built (and stored). Errors are
    those of `load` and `compile`."""
    folder = private_cache_dir("compile", directory, without=_WITHOUT) if enabled() else None
    key = _key(path, sets, options, fused, c, numba) if folder is not None else None
    if key is not None:
        found = _lookup(folder / f"{key}.bin")
        if found is not None:
            return found
    made = _build(path, sets, options, fused, c, numba)
    if key is not None:
        _store(folder, f"{key}.bin", made)
    return made


# -- the key ------------------------------------------------------------------------------------------


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def code_fingerprint() -> str:
    """SHA-256 of the name, size and modification time of every Python file of the engine and
    the block library (an edited source file changes it)."""
    h = hashlib.sha256()
    for root in (_ENGINE_DIR, _ENGINE_DIR.parent / "blocks"):
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            for name in sorted(filenames):
                if name.endswith(".py"):
                    st = os.stat(os.path.join(dirpath, name))
                    h.update(f"{dirpath}/{name}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def _key(path: str, sets: dict, options: dict, fused: bool, c: bool, numba: bool) -> str | None:
    """The entry's name, or None when the diagram cannot be read (loading it says why)."""
    try:
        text = read_text(path)
        resolved = str(Path(path).resolve())
    except (DiagramError, OSError, RuntimeError):
        return None
    import numpy as np
    from ..base.version import __version__
    from ..plan.sizecheck import MAX_FUSED_ELEMENTS
    parts = [FORMAT, __version__, sys.version, sys.prefix, np.__version__, code_fingerprint(), str(path), resolved,
             _sha(text), sorted((str(k), str(v)) for k, v in sets.items()),
             sorted((k, repr(v)) for k, v in options.items()), sorted(limits.current().items()), fused,
             c, numba, MAX_FUSED_ELEMENTS]
    return hashlib.sha256(json.dumps(parts, default=repr).encode()).hexdigest()


# -- building an entry ------------------------------------------------------------------------------


def _build(path: str, sets: dict, options: dict, fused: bool, c: bool, numba: bool) -> Compiled:
    from ..format.diagram import load
    from ..plan.codegen import CodeTooLarge, generate
    from ..plan.compiler import compile
    d = load(path)
    plan = compile(d, params=sets, **options)
    code = c_code = None
    if c:
        from .c_backend import c_code as generate_c
        c_code = generate_c(plan)
    if fused and (c_code is None or isinstance(c_code, str)):
        try:
            code = generate(plan)
        except CodeTooLarge:
            pass  # the runner says so and runs the interpreter
    numba_code = None
    if numba:
        from ..plan.sizecheck import CodeTooLarge as TooLarge
        from .numba_backend import BackendUnavailable, numba_source
        try:
            numba_code = numba_source(plan)
        except (BackendUnavailable, TooLarge):
            pass  # the numba backend says why when it runs
    return Compiled(d, plan, code, False, c_code, numba_code)


def _diagram_files(d: Any, seen: set[str]) -> None:
    """The resolved paths of the subsystem files `d` includes, at every depth, into `seen`."""
    for spec in d.blocks.values():
        sub = getattr(spec, "sub", None)
        if sub is None:
            continue
        if sub.path is not None:
            seen.add(str(Path(sub.path).resolve()))
        _diagram_files(sub, seen)


def _module_files(plan: Any) -> list[tuple[str, int, int]]:
    """(file, size, mtime_ns) of the module of every block class the plan uses."""
    files = set()
    for nd in plan.nodes:
        module = sys.modules.get(type(nd.block).__module__)
        file = getattr(module, "__file__", None)
        if file:
            files.add(file)
    out = []
    for file in sorted(files):
        st = os.stat(file)
        out.append((file, st.st_size, st.st_mtime_ns))
    return out


def _store(folder: Path, name: str, made: Compiled) -> None:
    """Write the entry atomically (mode 0600); an entry that cannot be pickled or written is
    simply not kept."""
    d, plan, code = made.diagram, made.plan, made.code
    if any(type(nd.block).not_cached for nd in plan.nodes):
        return  # e.g. an FMU block: it depends on a file the key does not cover
    subs: set[str] = set()
    _diagram_files(d, subs)
    top = str(Path(d.path).resolve()) if d.path is not None else None
    try:
        files = [(f, _sha(read_text(f))) for f in sorted(subs - {top})]
        entry = {"files": files, "modules": _module_files(plan), "diagram": RunDiagram.of(d), "plan": plan,
                 "code": None, "c": _c_entry(made.c),
                 "numba": None if made.numba is None else dict(vars(made.numba))}
        if code is not None:
            entry["code"] = _code_entry(code, plan)
        buffer = io.BytesIO()
        _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(entry)
        payload = buffer.getvalue()
    except (DiagramError, OSError, pickle.PicklingError, TypeError, AttributeError, ValueError):
        return  # ValueError: e.g. ctypes objects holding pointers
    data = MAGIC + b" " + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, folder / name)
    except OSError:
        try:
            os.unlink(tmp)
        except (OSError, UnboundLocalError):
            pass


def _code_entry(code: Any, plan: Any) -> dict:
    """The fused code without its functions: the source, its bytecode, the generator's
    globals (what the source names besides what it defines) and the layout fields."""
    namespace = code.step.__globals__
    own = {k for k, v in namespace.items() if getattr(v, "__globals__", None) is namespace}
    names = {k: v for k, v in namespace.items() if not k.startswith("__") and k not in own}
    bytecode = marshal.dumps(compile(code.source, _filename(plan), "exec"))
    return {"source": code.source, "sha256": code.sha256, "bytecode": bytecode, "globals": names,
            "fields": {f: getattr(code, f) for f in _FIELDS}}


def _c_entry(c: Any) -> dict | None:
    """The C code as plain data: its fields (source, sha256, prefix, layout), or why there is none."""
    if c is None:
        return None
    if isinstance(c, str):
        return {"none": c}
    return {"fields": dict(vars(c))}


def _c_code(entry: dict | None) -> Any:
    """The cached C code (its attributes, without importing the C generator), the reason there
    is none, None when none was kept; `_STALE` if its source is not the one hashed."""
    if entry is None:
        return None
    if "none" in entry:
        return str(entry["none"])
    fields = entry["fields"]
    if not _source_matches(fields):
        return _STALE
    return SimpleNamespace(**fields)


def _numba_source(fields: dict | None) -> Any:
    """The cached numba source (a `NumbaSource`), None when none was kept, `_STALE` if its
    source is not the one hashed."""
    if fields is None:
        return None
    if not _source_matches(fields):
        return _STALE
    from .numba_backend import NumbaSource
    return NumbaSource(**fields)


def _source_matches(fields: dict) -> bool:
    """The generated source in `fields` is the one its ``sha256`` names (fused, C and numba alike)."""
    return _sha(fields["source"]) == fields["sha256"]


_STALE = object()
_FIELDS = ("batch", "n_xd", "n_held", "host_slices", "xd_slices", "held")


def _filename(plan: Any) -> str:
    return f"<blockrun fused {plan.name}>"  # as codegen.generate names it


def _fused_code(entry: dict, plan: Any) -> Any:
    """The cached fused code made runnable again, or None if its source is not the one hashed."""
    from ..plan.codegen import FusedCode
    if not _source_matches(entry):
        return None
    namespace = dict(entry["globals"])
    exec(marshal.loads(entry["bytecode"]), namespace)  # checked: private file, payload and source hashes
    return FusedCode(entry["source"], namespace["step"], namespace["record_now"], namespace["observe"],
                     sha256=entry["sha256"], **entry["fields"])


class _Pickler(pickle.Pickler):
    """Modules (the generated code's np and math) are pickled by name."""

    def persistent_id(self, obj: Any) -> Any:
        return ("module", obj.__name__) if isinstance(obj, ModuleType) else None


class _Unpickler(pickle.Unpickler):
    def persistent_load(self, pid: Any) -> Any:
        kind, name = pid
        if kind != "module":
            raise pickle.UnpicklingError(f"unknown persistent id {kind!r}")
        return importlib.import_module(name)


# -- reading an entry -------------------------------------------------------------------------------


def _lookup(file: Path) -> Compiled | None:
    """The entry in `file` if it exists, is ours, reads back whole and still matches."""
    why = untrusted_file(file)
    if why is not None:
        warn_once(f"not using the compile cache entry {file}: {why}; {_WITHOUT}")
        return None
    try:
        fd = os.open(file, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None  # not there yet (or gone): a miss
    with os.fdopen(fd, "rb") as f:
        data = f.read()
    head, _, payload = data.partition(b"\n")
    if head != MAGIC + b" " + hashlib.sha256(payload).hexdigest().encode():
        return None  # torn or corrupted
    try:
        entry = _Unpickler(io.BytesIO(payload)).load()
    except Exception:  # noqa: BLE001 - a pickle of another version: any failure is a miss
        return None
    if not _still_matches(entry):
        return None
    code = _fused_code(entry["code"], entry["plan"]) if entry["code"] is not None else None
    if entry["code"] is not None and code is None:
        return None
    c = _c_code(entry.get("c"))
    if c is _STALE:
        return None
    numba = _numba_source(entry.get("numba"))
    if numba is _STALE:
        return None
    return Compiled(entry["diagram"], entry["plan"], code, True, c, numba)


def _still_matches(entry: dict) -> bool:
    for file, sha in entry["files"]:
        try:
            if _sha(read_text(file)) != sha:
                return False
        except DiagramError:
            return False
    for file, size, mtime in entry["modules"]:
        try:
            st = os.stat(file)
        except OSError:
            return False
        if (st.st_size, st.st_mtime_ns) != (size, mtime):
            return False
    return True
