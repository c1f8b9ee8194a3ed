"""Recorded signals of a run, and writing them as CSV, NPZ or Parquet (atomically).

Every file is written to a temporary file beside it and renamed over it when complete. A
write that fails (a full disk, a read-only file system) removes its temporary and raises
`OutputError` naming the file and the reason."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..base.errors import DiagramError, Location, OutputError


class Recording:
    """The diagram's `record` columns over time: ``time`` (T,), each column (T, N, *shape).

    Rows are stored as one float table per chunk, (T, N, C) with C the total number of
    recorded elements, so that recording costs little per step and converting is done once.
    """

    def __init__(self, plan: Any, stream: "CsvStream | ParquetStream | None" = None, keep: bool = True) -> None:
        self.stream = stream  # when set, rows go to the file as they come and are not kept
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


def _temporary_beside(path: Path) -> tuple[int, str]:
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


def _remove(tmp: str) -> None:
    """Remove a temporary file that will not be completed (it must not keep a full disk full)."""
    try:
        os.unlink(tmp)
    except OSError:
        pass


def _atomic_write(path: Path, write: Any, binary: bool = False) -> None:
    """Write `path` through a temporary file renamed over it: a reader sees the old file or the
    whole new one. A failure removes the temporary and raises OutputError naming `path`."""
    fd, tmp = _temporary_beside(path)
    try:
        with os.fdopen(fd, "wb" if binary else "w", newline="" if not binary else None) as f:
            write(f)
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise OutputError(path, exc) from None
    except BaseException:
        _remove(tmp)
        raise


def write_csv(rec: Recording, path: Path, instance: int = 0) -> None:
    """CSV with a header line; numbers at 17 significant digits, so values round-trip exactly."""
    table = rec.table(instance)

    def write(f: Any) -> None:
        f.write(",".join(rec.header()) + "\n")
        for row in table:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    _atomic_write(path, write)


class _Stream:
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


class CsvStream(_Stream):
    """signals.csv written while the run goes (one instance): a temporary file beside the
    target, renamed over it by `close`, so memory stays bounded however long the run is and
    a reader never sees a half-written file."""

    def __init__(self, path: Path, header: list[str]) -> None:
        self.path = Path(path)
        fd, self.tmp = _temporary_beside(self.path)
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
        _remove(self.tmp)


def write_npz(rec: Recording, path: Path) -> None:
    arrays = {"time": rec.time}
    for name in rec.names:
        arrays[name] = rec.column(name)
    _atomic_write(path, lambda f: np.savez(f, **arrays), binary=True)


def write_npz_instance(rec: Recording, path: Path, instance: int) -> None:
    """One batch instance's columns as NPZ, laid out like a single run's: time (T,), each
    column (T, 1, *shape)."""
    arrays = {"time": rec.time}
    for name in rec.names:
        arrays[name] = rec.column(name)[:, instance:instance + 1]
    _atomic_write(path, lambda f: np.savez(f, **arrays), binary=True)


def write_json(data: dict, path: Path) -> None:
    _atomic_write(path, lambda f: (json.dump(data, f, indent=2, default=_json_default), f.write("\n")))


def _json_default(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return str(v)


# -- Parquet (optional: pip install 'blockrun[parquet]') ----------------------------------------------

#: schema metadata: what run.json says about the run before it starts (diagram, hash, params, seeds, units, versions)
PARQUET_METADATA_KEY = b"blockrun"
#: file key-value metadata, written when the file is closed: how the run ended (status, t_final, steps, ...)
PARQUET_RESULT_KEY = b"blockrun.result"
RESULT_FIELDS = ("status", "message", "t_final", "steps", "faults", "first_fault", "rows", "wall_time_s")


class ParquetUnavailable(RuntimeError):
    """pyarrow is not installed."""


def require_pyarrow() -> Any:
    """The pyarrow module (with pyarrow.parquet loaded), or ParquetUnavailable with the install hint."""
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise ParquetUnavailable("Parquet output needs pyarrow: pip install 'blockrun[parquet]'") from None
    return pyarrow


def check_format_available(fmt: str, others: str) -> None:
    """Before a command starts: ``--format parquet`` without pyarrow is a usage error naming
    the install and the `others` formats to use instead."""
    if fmt != "parquet":
        return
    try:
        require_pyarrow()
    except ParquetUnavailable as exc:
        raise DiagramError(f"--format parquet: {exc}", Location("<command line>"),
                           hint=f"or use {others}") from None


def parquet_schema(header: list[str], units: dict[str, str], metadata: dict | None = None) -> Any:
    """One float64 column per header entry, each with its unit in the field metadata
    (b"unit"); the run's metadata as JSON under the schema key b"blockrun"."""
    pa = require_pyarrow()
    fields = [pa.field(name, pa.float64(), nullable=False,
                       metadata={b"unit": units.get(name, "").encode()}) for name in header]
    meta = {PARQUET_METADATA_KEY: json.dumps(metadata, default=_json_default).encode()} if metadata else None
    return pa.schema(fields, metadata=meta)


class ParquetStream(_Stream):
    """signals.parquet written while the run goes (one instance), one row group per chunk,
    into a temporary file renamed over the target by `close`. The schema metadata holds
    what is known when the run starts (`metadata`); set `.metadata` to the final run.json
    before `close` and how the run ended goes into the file's key-value metadata."""

    def __init__(self, path: Path, header: list[str], units: dict[str, str], metadata: dict | None = None) -> None:
        pa = require_pyarrow()
        self.path = Path(path)
        fd, self.tmp = _temporary_beside(self.path)
        os.close(fd)
        self.schema = parquet_schema(header, units, metadata)
        self.metadata: dict | None = None
        self._pa = pa
        self.writer: Any = None
        self._guarded(self._open)

    def _open(self) -> None:
        self.writer = self._pa.parquet.ParquetWriter(self.tmp, self.schema)

    def write(self, times: np.ndarray, table: np.ndarray) -> None:
        rows = np.concatenate([np.asarray(times, dtype=float)[:, None], table], axis=1)
        columns = [self._pa.array(rows[:, j], type=self._pa.float64()) for j in range(rows.shape[1])]
        self._guarded(self.writer.write_table, self._pa.Table.from_arrays(columns, schema=self.schema))

    def close(self) -> None:
        if self.metadata is not None:
            result = {k: self.metadata.get(k) for k in RESULT_FIELDS}
            self.writer.add_key_value_metadata({PARQUET_RESULT_KEY.decode(): json.dumps(result, default=_json_default)})
        self._guarded(self.writer.close)
        self._guarded(os.replace, self.tmp, self.path)

    def abort(self) -> None:
        """Give the file up: close the writer and remove the temporary."""
        try:
            if self.writer is not None:
                self.writer.close()
        except OSError:
            pass
        _remove(self.tmp)


def write_parquet(rec: Recording, path: Path, units: dict[str, str], metadata: dict | None = None,
                  instance: int = 0) -> None:
    """One instance's table as Parquet: `units` in the field metadata, `metadata` (the run's
    run.json) as JSON in the schema metadata."""
    pa = require_pyarrow()
    table = rec.table(instance)
    schema = parquet_schema(rec.header(), units, metadata)
    if metadata is not None:
        result = {k: metadata.get(k) for k in RESULT_FIELDS if k in metadata}
        schema = schema.with_metadata({**schema.metadata, PARQUET_RESULT_KEY: json.dumps(result, default=_json_default)})
    arrow = pa.Table.from_arrays([pa.array(table[:, j], type=pa.float64()) for j in range(table.shape[1])],
                                 schema=schema)
    _atomic_write(path, lambda f: pa.parquet.write_table(arrow, f), binary=True)


class ParquetRun(NamedTuple):
    """A signals.parquet file read back: ``run.header`` (column names, ``time`` first),
    ``run.data`` (T, C) float64, ``run.units`` (column -> unit, ``""`` when none) and ``run.info``
    (the run's description merged with how it ended, as in run.json). It still unpacks as
    ``header, data, units, info = read_parquet(path)``."""

    header: list[str]
    data: np.ndarray
    units: dict[str, str]
    info: dict

    def column(self, name: str) -> np.ndarray:
        """One column by name, e.g. ``run.column("time")``; KeyError names the columns there are."""
        if name not in self.header:
            raise KeyError(f"no column {name!r}; the columns are {', '.join(self.header)}")
        return self.data[:, self.header.index(name)]


def read_parquet(path: Path) -> ParquetRun:
    """Read a signals.parquet file written by blockrun (see `ParquetRun`)."""
    pa = require_pyarrow()
    table = pa.parquet.read_table(path)
    header = list(table.column_names)
    data = np.column_stack([table.column(n).to_numpy() for n in header]) if header else np.zeros((0, 0))
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in table.schema}
    meta = dict(table.schema.metadata or {})
    meta.update(pa.parquet.read_metadata(path).metadata or {})
    info = json.loads(meta[PARQUET_METADATA_KEY]) if PARQUET_METADATA_KEY in meta else {}
    if PARQUET_RESULT_KEY in meta:
        info.update(json.loads(meta[PARQUET_RESULT_KEY]))
    return ParquetRun(header, data, units, info)
