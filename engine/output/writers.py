"""A recording written out: signals.csv (all at once, or streamed while the run goes), NPZ, and
run.json; each file atomically (engine/output/atomic.py). Parquet is engine/output/parquet.py's.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .atomic import StreamedFile, atomic_write, remove_temporary, temporary_beside
from .recording import Recording


def csv_lines(table: np.ndarray, first: np.ndarray | None = None) -> bytes:
    """The rows of a 2-D table as CSV lines in ASCII, each number as Python's repr of the float
    (the shortest text that reads back as exactly the same double: ``0.1``, ``1e-05``, ``-0.0``,
    ``5e-324``, ``nan``, ``inf``), each row after its value in `first` when given (a time column
    kept apart from the table). Booleans and integers are written as floats (``1.0``).

    The table becomes lists of Python floats in one step (``tolist``), so each value costs one
    repr and nothing else; formatting the floats is then nearly all of the time."""
    rows = np.asarray(table, dtype=float)
    if first is not None:
        rows = np.concatenate([np.asarray(first, dtype=float).reshape(-1, 1), rows], axis=1)
    return "".join([",".join(map(repr, row)) + "\n" for row in rows.tolist()]).encode("ascii")


Lines = Callable[..., "bytes | memoryview"]  # csv_lines(table, first=None), or one that writes the same


def write_csv(rec: Recording, path: Path, instance: int = 0, lines: Lines = csv_lines) -> None:
    """CSV with a header line; numbers as the shortest text that round-trips (`csv_lines`, or
    `lines` that writes the same text: engine/backends/csvtext.py's, in C)."""
    table = rec.table(instance)

    def write(f: Any) -> None:
        f.write((",".join(rec.header()) + "\n").encode("utf-8"))
        f.write(lines(table))
    atomic_write(path, write, binary=True)


class CsvStream(StreamedFile):
    """signals.csv written while the run goes (one instance): a temporary file beside the
    target, renamed over it by `close`, so memory stays bounded however long the run is and
    a reader never sees a half-written file. Written in binary: the lines are ASCII and the
    header UTF-8 (a signal's name may be any text)."""

    def __init__(self, path: Path, header: list[str], lines: Lines = csv_lines) -> None:
        self.path = Path(path)
        self.lines = lines  # the rows' text: `csv_lines`, or one that writes the same (in C)
        fd, self.tmp = temporary_beside(self.path)
        self.f = os.fdopen(fd, "wb")
        self._guarded(self.f.write, (",".join(header) + "\n").encode("utf-8"))

    def write(self, times: np.ndarray, table: np.ndarray) -> None:
        self._guarded(self.f.write, self.lines(table, times))

    def close(self) -> None:
        self._guarded(self.f.close)
        self._guarded(os.replace, self.tmp, self.path)

    def abort(self) -> None:
        """Give the file up: close it (its buffered rows may not fit either) and remove the temporary."""
        try:
            self.f.close()
        except OSError:
            pass
        remove_temporary(self.tmp)


def write_npz(rec: Recording, path: Path) -> None:
    arrays = {"time": rec.time}
    for name in rec.names:
        arrays[name] = rec.column(name)
    atomic_write(path, lambda f: np.savez(f, **arrays), binary=True)


def write_npz_instance(rec: Recording, path: Path, instance: int) -> None:
    """One batch instance's columns as NPZ, laid out like a single run's: time (T,), each
    column (T, 1, *shape)."""
    arrays = {"time": rec.time}
    for name in rec.names:
        arrays[name] = rec.column(name)[:, instance:instance + 1]
    atomic_write(path, lambda f: np.savez(f, **arrays), binary=True)


def write_json(data: dict, path: Path) -> None:
    atomic_write(path, lambda f: (json.dump(data, f, indent=2, default=json_default), f.write("\n")))


def json_default(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return str(v)
