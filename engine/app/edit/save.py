"""Saving edited files: refused if a file changed on disk since it was opened, else each file
written atomically (a temporary file beside it, renamed over it; its permissions kept) after
its previous contents went to one backup, ``NAME.yaml.bak`` beside it (replaced at each save).

A file whose text was not edited is not written at all (it stays the same bytes, with the
same modification time, and gets no backup).
"""
from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

from ...base.errors import DiagramError, Location
from ...output.atomic import atomic_write
from .document import Document, file_digest
from .operations import check
from .workspace import Workspace

BACKUP_SUFFIX = ".bak"


def backup_path(path: Path) -> Path:
    """Where the contents a save replaces are kept: ``NAME.yaml.bak`` beside the file."""
    return path.with_name(path.name + BACKUP_SUFFIX)


def check_unchanged_on_disk(doc: Document) -> None:
    if file_digest(doc.path) != doc.digest:
        raise DiagramError("the file changed on disk since it was opened; the edits were not saved",
                           Location(doc.shown),
                           hint="open it again (reload) and redo the edits, or undo the change on disk")


def _write(path: Path, data: bytes, mode: int) -> None:
    def write(f: Any) -> None:
        f.write(data)
        f.flush()
        os.fchmod(f.fileno(), mode)
        os.fsync(f.fileno())
    atomic_write(path, write, binary=True)


def save(ws: Workspace, allow_invalid: bool = False, backup: bool = True) -> list[Document]:
    """Write every edited file of the workspace; return those written. The edited diagram must
    validate (its DiagramError is raised, nothing written) unless `allow_invalid`, the explicit
    choice to save it anyway; all files are checked against the disk before any is written."""
    docs = ws.changed()
    if docs and not allow_invalid:
        error, _ = check(ws)
        if error is not None:
            raise error
    for doc in docs:
        check_unchanged_on_disk(doc)
    for doc in docs:
        target = doc.path.resolve()  # through a symbolic link, not over it
        old = target.read_bytes()
        mode = stat.S_IMODE(target.stat().st_mode)
        if backup:
            _write(backup_path(target), old, mode)
        data = doc.encoded()
        _write(target, data, mode)
        doc.original = doc.text
        doc.digest = file_digest(target) or ""
    return docs
