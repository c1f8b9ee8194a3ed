"""Recorded signals of a run, and writing them as CSV or NPZ (atomically)."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


class Recording:
    """The diagram's `record` columns over time: ``time`` (T,), each column (T, N, *shape).

    Rows are stored as one float table per chunk, (T, N, C) with C the total number of
    recorded elements, so that recording costs little per step and converting is done once.
    """

    def __init__(self, plan: Any, stream: "CsvStream | None" = None) -> None:
        self.stream = stream  # when set, rows go to the file as they come and are not kept
        self.last_time: float | None = None
        self.names = [name for name, _ in plan.record]
        self.shapes = [plan.signals[sid].shape for _, sid in plan.record]
        self.n = plan.n
        sizes = [int(np.prod(s)) if s else 1 for s in self.shapes]
        self._slices = []
        pos = 0
        for size in sizes:
            self._slices.append((pos, pos + size))
            pos += size
        self.width = pos
        self._times: list[np.ndarray] = []
        self._chunks: list[np.ndarray] = []
        self._pend_t: list[float] = []
        self._pend: list[np.ndarray] = []
        self._count = 0

    def append(self, t: float, row: list[np.ndarray]) -> None:
        """One row: a list of arrays (N, *shape), one per column."""
        n = self.n
        flat = (np.concatenate([np.asarray(v, dtype=float).reshape(n, -1) for v in row], axis=1)
                if row else np.zeros((n, 0)))
        self._pend_t.append(t)
        self._pend.append(flat)
        self._count += 1
        self.last_time = t
        if self.stream is not None and len(self._pend) >= 1000:
            self._flush()

    def extend(self, times: Any, table: np.ndarray) -> None:
        """Many rows at once: times (T,) and a table (T, N, C)."""
        times = np.asarray(times, dtype=float)
        if not len(times):
            return
        self._flush()
        self._keep(times, np.asarray(table, dtype=float).reshape(len(times), self.n, self.width))
        self._count += len(times)
        self.last_time = float(times[-1])

    def _flush(self) -> None:
        if self._pend:
            times, chunk = np.array(self._pend_t, dtype=float), np.stack(self._pend)
            self._pend_t, self._pend = [], []
            self._keep(times, chunk)

    def _keep(self, times: np.ndarray, chunk: np.ndarray) -> None:
        if self.stream is not None:
            self.stream.write(times, chunk[:, 0, :])
        else:
            self._times.append(times)
            self._chunks.append(chunk)

    def close(self) -> None:
        """Write what is pending and, when streaming, finish the file (atomically renamed)."""
        self._flush()
        if self.stream is not None:
            self.stream.close()

    def _data(self) -> tuple[np.ndarray, np.ndarray]:
        self._flush()
        if len(self._chunks) > 1:
            self._times = [np.concatenate(self._times)]
            self._chunks = [np.concatenate(self._chunks)]
        if not self._chunks:
            return np.zeros(0), np.zeros((0, self.n, self.width))
        return self._times[0], self._chunks[0]

    def __len__(self) -> int:
        return self._count

    @property
    def time(self) -> np.ndarray:
        return self._data()[0].copy()

    def column(self, name: str) -> np.ndarray:
        """Array (T, N, *shape) of one recorded column."""
        i = self.names.index(name)
        a, b = self._slices[i]
        data = self._data()[1]
        return data[:, :, a:b].reshape((len(data), self.n, *self.shapes[i])).copy()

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
        times, data = self._data()
        return np.concatenate([times[:, None], data[:, instance, :]], axis=1)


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


class CsvStream:
    """signals.csv written while the run goes (one instance): a temporary file beside the
    target, renamed over it by `close`, so memory stays bounded however long the run is and
    a reader never sees a half-written file."""

    def __init__(self, path: Path, header: list[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(prefix="." + self.path.name + ".", dir=self.path.parent)
        self.f = os.fdopen(fd, "w", newline="")
        self.f.write(",".join(header) + "\n")

    def write(self, times: np.ndarray, table: np.ndarray) -> None:
        rows = np.concatenate([np.asarray(times, dtype=float)[:, None], table], axis=1)
        self.f.write("".join(",".join(map(repr, map(float, row))) + "\n" for row in rows))

    def close(self) -> None:
        self.f.close()
        os.replace(self.tmp, self.path)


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
