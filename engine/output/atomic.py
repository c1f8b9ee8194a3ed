"""Writing a file atomically: through a temporary file beside it, renamed over it when complete.

A reader sees the old file or the whole new one, never a part. A write that fails (a full
disk, a read-only file system) removes its temporary and raises `OutputError` naming the file
and the reason. `StreamedFile` is the same for a file written while a run goes.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from ..base.errors import OutputError


def temporary_beside(path: Path) -> tuple[int, str]:
    """A temporary file in `path`'s folder (renamed over `path` when complete), with the
    permissions an ordinary new file gets (mkstemp's are owner-only). OutputError if it
    cannot be made."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", dir=path.parent)
    except OSError as exc:
        raise OutputError(path, exc) from None
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    return fd, tmp


def remove_temporary(tmp: str) -> None:
    """Remove a temporary file that will not be completed (it must not keep a full disk full)."""
    try:
        os.unlink(tmp)
    except OSError:
        pass


def atomic_write(path: Path, write: Any, binary: bool = False) -> None:
    """Write `path` through a temporary file renamed over it: a reader sees the old file or the
    whole new one. A failure removes the temporary and raises OutputError naming `path`."""
    fd, tmp = temporary_beside(path)
    try:
        with os.fdopen(fd, "wb" if binary else "w", newline="" if not binary else None) as f:
            write(f)
        os.replace(tmp, path)
    except OSError as exc:
        remove_temporary(tmp)
        raise OutputError(path, exc) from None
    except BaseException:
        remove_temporary(tmp)
        raise


class StreamedFile:
    """A signals file written while the run goes, into the temporary `self.tmp` beside
    `self.path`: a subclass defines `abort` (give the file up, remove the temporary)."""

    path: Path
    tmp: str

    def abort(self) -> None:
        raise NotImplementedError

    def _guarded(self, action: Any, *args: Any) -> None:
        """Run a write; on failure remove the temporary and raise OutputError naming the file."""
        try:
            action(*args)
        except OSError as exc:
            self.abort()
            raise OutputError(self.path, exc) from None
