"""The compiled numba module of a plan, and numba's on-disk cache of its machine code.

The generated module is written once to ``$XDG_CACHE_HOME/blockrun/numba/br_<sha256>.py``
(default ``~/.cache/blockrun/numba``), and numba's on-disk cache of its machine code goes to
the ``__pycache__`` folder beside it, so that a second process is spared the compile time.
The folder is used only if it is private (`blockrun.engine.backends.cachedir`: yours, mode 0700, no
symlink, no folder on the way writable by others); the module is always compiled from the
code generated here, never from what a cache file holds. Otherwise numba compiles in memory
and a `CacheWarning` says once which folder, why and how to fix it.

numba is imported only when a module is compiled (`place`, `exec_module`).
"""
from __future__ import annotations

import functools
import hashlib
import linecache
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Any, Callable

from .cachedir import NotPrivate, private_cache_dir, private_dir, untrusted_file, warn_not_used, warn_once

# The module is compiled from its source text held here, never from what a file holds: its
# file br_<sha256>.py (in a folder `cachedir.private_dir` checked) exists for numba, whose disk
# cache (index and machine code, both pickles) lives in the __pycache__ folder beside it and
# is keyed on it. numba's own search for a cache folder (NUMBA_CACHE_DIR, a user-wide
# ~/.cache/numba, ...) is bypassed: `_cache_class` pins it to that __pycache__, whose files
# for this module are checked before numba may read them. Without a private folder, numba
# compiles in memory and nothing is read from or written to disk.

_WITHOUT = ("numba compiles in memory instead (each process compiles again; nothing is read from or "
            "written to disk)")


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
    """The module's ``_njit(signature, parallel=False)``: numba.njit(signature, error_model="numpy",
    parallel=parallel), compiled at once (no other signatures later), with the disk cache `cache`
    in `folder` (or none)."""
    import numba

    def njit(signature: str, parallel: bool = False) -> Callable:
        def compile_now(func: Callable) -> Any:
            dispatcher = numba.njit(error_model="numpy", parallel=parallel)(func)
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


def place(directory: Path | None, sha: str, source: str) -> tuple[Path | None, Callable]:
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


def exec_module(source: str, sha: str, path: Path | None, njit: Callable) -> ModuleType:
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
