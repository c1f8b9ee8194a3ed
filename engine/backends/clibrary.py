"""Shared libraries built from C source by the system compiler, kept in a private cache folder.

``$XDG_CACHE_HOME/blockrun/c/br_<key>.so`` (default ``~/.cache/blockrun/c``): the folder is used
only if private (`blockrun.engine.backends.cachedir`), and a library file is loaded only if it
is a regular file of yours not writable by others; otherwise the library is built in a fresh
private temporary folder, removed after loading, and a `CacheWarning` says once why. Used by
the C backend and the CSV writer's number formatter (engine/backends/csvtext.py).
"""
from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
from pathlib import Path

from .cachedir import cache_home, private_cache_dir, untrusted_file, warn_not_used
from .ccompile import build_shared

_WITHOUT = "the C library is built in a temporary folder instead (each process builds it again)"
_LIBS: dict[str, ctypes.CDLL] = {}


def default_cache_dir() -> Path:
    """$XDG_CACHE_HOME/blockrun/c (default ~/.cache/blockrun/c; used only if private)."""
    return cache_home() / "blockrun" / "c"


def _build_into(folder: Path, name: str, source: str) -> Path:
    """Build ``<folder>/<name>.so`` from `source` (written beside it), atomically."""
    c_file = folder / f"{name}.c"
    c_file.write_text(source)
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".so", dir=folder)
    os.close(fd)
    try:
        build_shared([c_file], Path(tmp))
        os.chmod(tmp, 0o700)
        os.replace(tmp, folder / f"{name}.so")
    except BaseException:
        if os.path.lexists(tmp):
            os.unlink(tmp)
        raise
    return folder / f"{name}.so"


def load_library(source: str, key: str, directory: Path | None = None) -> ctypes.CDLL:
    """The library built from the C `source` (`key`: a hash of it and the compiler's identity),
    from the private cache folder if it holds it. Raises `CompilerUnavailable`, or OSError when
    the built library does not load."""
    lib = _LIBS.get(key)
    if lib is not None:
        return lib
    name = f"br_{key}"
    folder = private_cache_dir("c", directory, without=_WITHOUT)
    if folder is not None:
        path = folder / f"{name}.so"
        why = untrusted_file(path)
        if why is None:
            if not path.exists():
                path = _build_into(folder, name, source)
            lib = ctypes.CDLL(str(path))
        else:
            warn_not_used(folder, f"{why} (it would be loaded as machine code)", _WITHOUT,
                          fix=f"delete the folder {folder} (blockrun makes it again)")
    if lib is None:
        tmp = Path(tempfile.mkdtemp(prefix="blockrun-c-"))  # mode 0700
        try:
            lib = ctypes.CDLL(str(_build_into(tmp, name, source)))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    _LIBS[key] = lib
    return lib
