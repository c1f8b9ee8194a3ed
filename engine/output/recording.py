"""Recorded signals of a run: `Recording`, the rows a backend records, by ``record`` column.

Writing them out is `blockrun.engine.output.writers`' (CSV, NPZ, run.json) and
`blockrun.engine.output.parquet`'s; a recording given a stream writes its rows to the file
as they come instead of keeping them.
"""
from __future__ import annotations

from typing import Any

import numpy as np


class Recording:
    """The diagram's `record` columns over time: ``time`` (T,), each column (T, N, *shape).

    Rows are stored as one float table per chunk, (T, N, C) with C the total number of
    recorded elements, so that recording costs little per step and converting is done once.
    """

    def __init__(self, plan: Any, stream: Any = None, keep: bool = True) -> None:
        #: when set (a writers.CsvStream or parquet.ParquetStream), rows go to the file as they
        #: come and are not kept
        self.stream = stream
        #: False: rows feed the metrics and the last row only (a Monte Carlo run without --keep-traces)
        self.keep = keep
        self.last_rows: np.ndarray | None = None  # (N, C): every instance's last recorded row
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
        self._last: tuple[float, np.ndarray] | None = None
        #: the diagram's metrics, computed from each chunk as it is kept or streamed (engine/format/metrics.py)
        self.metrics: Any = None

    def append(self, t: float, row: list[np.ndarray]) -> None:
        """One row: a list of arrays (N, *shape), one per column."""
        n = self.n
        flat = (np.concatenate([np.asarray(v, dtype=float).reshape(n, -1) for v in row], axis=1)
                if row else np.zeros((n, 0)))
        self._pend_t.append(t)
        self._pend.append(flat)
        self._count += 1
        self.last_time = t
        self._last = (t, flat[0])
        if len(self._pend) >= 1000:  # one (1000, N, C) float table: 8 bytes a value, not ~16 per value
            self.flush()                # plus ~150 per row as a thousand small arrays and floats

    def extend(self, times: Any, table: np.ndarray) -> None:
        """Many rows at once: times (T,) and a table (T, N, C)."""
        times = np.asarray(times, dtype=float)
        if not len(times):
            return
        self.flush()
        table = np.asarray(table, dtype=float).reshape(len(times), self.n, self.width)
        self._keep(times, table)
        self._count += len(times)
        self.last_time = float(times[-1])
        self._last = (self.last_time, table[-1, 0].copy())

    def merge(self, parts: list["Recording"]) -> None:
        """Take the rows of `parts`, the recordings of consecutive chunks of this batch's instances
        run apart (in instance order, all at the same times), as if recorded here; without
        traces (``keep=False``), their row count, last time and last rows."""
        if sum(p.n for p in parts) != self.n or any(p.width != self.width for p in parts):
            raise ValueError(f"the parts record {sum(p.n for p in parts)} instances of width "
                             f"{parts[0].width if parts else 0}; this batch has {self.n} of width {self.width}")
        if self.keep:
            tables = [p._data() for p in parts]
            self.extend(tables[0][0], np.concatenate([table for _, table in tables], axis=1))
            return
        self._count, self.last_time, self._last = parts[0]._count, parts[0].last_time, parts[0]._last
        rows = [p.last_rows for p in parts]
        self.last_rows = np.concatenate(rows, axis=0) if all(r is not None for r in rows) else None

    def flush(self) -> None:
        """Move the rows recorded one at a time into the kept table (or the stream), and so into
        the metrics."""
        if self._pend:
            times, chunk = np.array(self._pend_t, dtype=float), np.stack(self._pend)
            self._pend_t, self._pend = [], []
            self._keep(times, chunk)

    def _keep(self, times: np.ndarray, chunk: np.ndarray) -> None:
        if self.metrics is not None:
            self.metrics.add(times, chunk)
        if len(times):
            self.last_rows = chunk[-1].copy()
        if self.stream is not None:
            self.stream.write(times, chunk[:, 0, :])
        elif self.keep:
            self._times.append(times)
            self._chunks.append(chunk)

    def close(self) -> None:
        """Write what is pending and, when streaming, finish the file (atomically renamed)."""
        self.flush()
        if self.stream is not None:
            self.stream.close()

    def _data(self) -> tuple[np.ndarray, np.ndarray]:
        self.flush()
        if len(self._chunks) > 1:
            self._times = [np.concatenate(self._times)]
            self._chunks = [np.concatenate(self._chunks)]
        if not self._chunks:
            return np.zeros(0), np.zeros((0, self.n, self.width))
        return self._times[0], self._chunks[0]

    def __len__(self) -> int:
        return self._count

    @property
    def last_row(self) -> np.ndarray | None:
        """Time and every element of the last recorded row of instance 0 (kept when streaming too)."""
        if self._last is None:
            return None
        return np.concatenate([[self._last[0]], self._last[1]])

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
