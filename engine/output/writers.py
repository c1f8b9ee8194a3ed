"""A recording written out: signals.csv (all at once, or streamed while the run goes), NPZ, and
run.json; each file atomically (engine/output/atomic.py). Parquet is engine/output/parquet.py's.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import StreamedFile, atomic_write, remove_temporary, temporary_beside
from .recording import Recording


def write_csv(rec: Recording, path: Path, instance: int = 0) -> None:
    """CSV with a header line; numbers at 17 significant digits, so values round-trip exactly."""
    table = rec.table(instance)

    def write(f: Any) -> None:
        f.write(",".join(rec.header()) + "\n")
        for row in table:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    atomic_write(path, write)


class CsvStream(StreamedFile):
    """signals.csv written while the run goes (one instance): a temporary file beside the
    target, renamed over it by `close`, so memory stays bounded however long the run is and
    a reader never sees a half-written file."""

    def __init__(self, path: Path, header: list[str]) -> None:
        self.path = Path(path)
        fd, self.tmp = temporary_beside(self.path)
        self.f = os.fdopen(fd, "w", newline="")
        self._guarded(self.f.write, ",".join(header) + "\n")

    def write(self, times: np.ndarray, table: np.ndarray) -> None:
        rows = np.concatenate([np.asarray(times, dtype=float)[:, None], table], axis=1)
        self._guarded(self.f.write, "".join(",".join(map(repr, map(float, row))) + "\n" for row in rows))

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
