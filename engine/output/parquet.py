"""Parquet signals files (optional: pip install 'blockrun[parquet]'): written at the end of a run,
or streamed while it goes (one row group per chunk), each column with its unit and the run's
run.json in the file's metadata; and read back (`read_parquet`).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..base.errors import DiagramError, Location
from .atomic import StreamedFile, atomic_write, remove_temporary, temporary_beside
from .recording import Recording
from .writers import json_default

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


def pyarrow_missing() -> str | None:
    """Why Parquet files cannot be written here (pyarrow is not installed, with the install
    hint), or None when they can."""
    try:
        require_pyarrow()
    except ParquetUnavailable as exc:
        return str(exc)
    return None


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
    meta = {PARQUET_METADATA_KEY: json.dumps(metadata, default=json_default).encode()} if metadata else None
    return pa.schema(fields, metadata=meta)


class ParquetStream(StreamedFile):
    """signals.parquet written while the run goes (one instance), one row group per chunk,
    into a temporary file renamed over the target by `close`. The schema metadata holds
    what is known when the run starts (`metadata`); set `.metadata` to the final run.json
    before `close` and how the run ended goes into the file's key-value metadata."""

    def __init__(self, path: Path, header: list[str], units: dict[str, str], metadata: dict | None = None) -> None:
        pa = require_pyarrow()
        self.path = Path(path)
        fd, self.tmp = temporary_beside(self.path)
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
            self.writer.add_key_value_metadata({PARQUET_RESULT_KEY.decode(): json.dumps(result, default=json_default)})
        self._guarded(self.writer.close)
        self._guarded(os.replace, self.tmp, self.path)

    def abort(self) -> None:
        """Give the file up: close the writer and remove the temporary."""
        try:
            if self.writer is not None:
                self.writer.close()
        except OSError:
            pass
        remove_temporary(self.tmp)


def write_parquet(rec: Recording, path: Path, units: dict[str, str], metadata: dict | None = None,
                  instance: int = 0) -> None:
    """One instance's table as Parquet: `units` in the field metadata, `metadata` (the run's
    run.json) as JSON in the schema metadata."""
    write_signals_table(path, rec.header(), rec.table(instance), units, metadata)


def write_signals_table(path: Path, header: list[str], table: np.ndarray, units: dict[str, str],
                        metadata: dict | None = None) -> None:
    """A signals table (T, C), ``time`` first, as Parquet (see `write_parquet`)."""
    pa = require_pyarrow()
    schema = parquet_schema(header, units, metadata)
    if metadata is not None:
        result = {k: metadata.get(k) for k in RESULT_FIELDS if k in metadata}
        schema = schema.with_metadata({**schema.metadata, PARQUET_RESULT_KEY: json.dumps(result, default=json_default)})
    arrow = pa.Table.from_arrays([pa.array(table[:, j], type=pa.float64()) for j in range(table.shape[1])],
                                 schema=schema)
    atomic_write(path, lambda f: pa.parquet.write_table(arrow, f), binary=True)


def write_table_parquet(path: Path, columns: list[tuple[str, str, list]], metadata: dict | None = None) -> None:
    """A table of typed columns as Parquet, atomically: each column (name, kind, values), kind
    ``int64``, ``float64`` or ``string``, None a null (a value that was not computed);
    `metadata` as JSON in the schema metadata (b"blockrun")."""
    pa = require_pyarrow()
    meta = {PARQUET_METADATA_KEY: json.dumps(metadata, default=json_default).encode()} if metadata else None
    schema = pa.schema([pa.field(name, getattr(pa, kind)()) for name, kind, _ in columns], metadata=meta)
    arrow = pa.Table.from_arrays([pa.array(values, type=getattr(pa, kind)()) for _, kind, values in columns],
                                 schema=schema)
    atomic_write(path, lambda f: pa.parquet.write_table(arrow, f), binary=True)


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
