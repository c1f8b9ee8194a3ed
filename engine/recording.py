"""Recorded signals of a run, and writing them as CSV or NPZ (atomically)."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


class Recording:
    """The diagram's `record` columns over time: ``time`` (T,), each column (T, N, *shape)."""

    def __init__(self, plan: Any) -> None:
        self.names = [name for name, _ in plan.record]
        self.shapes = [plan.signals[sid].shape for _, sid in plan.record]
        self.n = plan.n
        self._time: list[float] = []
        self._rows: list[list[np.ndarray]] = []

    def append(self, t: float, row: list[np.ndarray]) -> None:
        self._time.append(t)
        self._rows.append([np.array(v, dtype=float) for v in row])

    def __len__(self) -> int:
        return len(self._time)

    @property
    def time(self) -> np.ndarray:
        return np.array(self._time, dtype=float)

    def column(self, name: str) -> np.ndarray:
        """Array (T, N, *shape) of one recorded column."""
        i = self.names.index(name)
        if not self._rows:
            return np.zeros((0, self.n, *self.shapes[i]))
        return np.stack([r[i] for r in self._rows])

    def __getitem__(self, name: str) -> np.ndarray:
        """Column without the batch axis when N = 1: (T,) or (T, n)."""
        c = self.column(name)
        return c[:, 0] if self.n == 1 else c

    def header(self) -> list[str]:
        cols = ["time"]
        for name, shape in zip(self.names, self.shapes):
            cols += [name] if shape == () else [f"{name}[{i}]" for i in range(shape[0])]
        return cols

    def table(self, instance: int = 0) -> np.ndarray:
        """2-D array: time, then every column element, for one batch instance."""
        parts = [self.time[:, None]]
        for i, shape in enumerate(self.shapes):
            if self._rows:
                c = np.stack([r[i][instance] for r in self._rows])
            else:
                c = np.zeros((0, *shape))
            size = int(np.prod(shape)) if shape else 1
            parts.append(c.reshape(len(self._time), size))
        return np.concatenate(parts, axis=1) if parts else np.zeros((0, 1))


def _atomic_write(path: Path, write: Any, binary: bool = False) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", dir=path.parent)
    try:
        with os.fdopen(fd, "wb" if binary else "w", newline="" if not binary else None) as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_csv(rec: Recording, path: Path, instance: int = 0) -> None:
    """CSV with a header line; numbers at 17 significant digits, so values round-trip exactly."""
    table = rec.table(instance)

    def write(f: Any) -> None:
        f.write(",".join(rec.header()) + "\n")
        for row in table:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    _atomic_write(path, write)


def write_npz(rec: Recording, path: Path) -> None:
    arrays = {"time": rec.time}
    for name in rec.names:
        arrays[name] = rec.column(name)
    _atomic_write(path, lambda f: np.savez(f, **arrays), binary=True)


def write_json(data: dict, path: Path) -> None:
    _atomic_write(path, lambda f: (json.dump(data, f, indent=2, default=_json_default), f.write("\n")))


def _json_default(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return str(v)
