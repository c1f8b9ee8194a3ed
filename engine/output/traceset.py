"""The traces of a batch (a sweep or Monte Carlo run with ``--keep-traces``) as one Parquet
dataset, partitioned by instance the Hive way::

    traces/instance=0/part-0.parquet
    traces/instance=1/part-0.parquet
    ...

Each part is a signals table as in signals.parquet (one float64 column per recorded column,
``time`` first, each column's unit in its field metadata, the instance's description as JSON
under b"blockrun"); the instance number is in the folder name only. It reads in one call::

    import pyarrow.dataset as ds
    table = ds.dataset("out/quad_fl/traces", partitioning="hive").to_table()
    frame = pandas.read_parquet("out/quad_fl/traces")      # with an 'instance' column

and joins with summary.parquet on ``instance`` for the swept or drawn values.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from .outdir import PART, TRACE_PARTITION, TRACES
from .parquet import read_parquet, write_signals_table

__all__ = ["TRACES", "PART", "part_path", "write_part", "signals_table", "parts"]


def part_path(folder: Path, instance: int) -> Path:
    """Where instance `instance`'s part of the dataset in `folder` goes."""
    return Path(folder) / f"instance={instance}" / PART


def write_part(folder: Path, instance: int, header: list[str], table: np.ndarray, units: dict[str, str],
               metadata: dict | None = None) -> None:
    """One instance's signals table (T, C) as its part of the dataset, written atomically."""
    write_signals_table(part_path(folder, instance), header, table, units, metadata)


def signals_table(path: Path) -> tuple[list[str], np.ndarray]:
    """(header, table (T, C)) of a signals.csv or signals.parquet file written by blockrun."""
    if Path(path).suffix == ".parquet":
        run = read_parquet(path)
        return run.header, run.data
    with open(path, encoding="utf-8") as f:
        header = f.readline().rstrip("\n").split(",")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # a run that recorded no row: "no data"
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)  # 17 digits: every float read back exactly
    return header, table.reshape(-1, len(header))


def parts(folder: Path) -> list[tuple[int, Path]]:
    """(instance, part file) of every part of the dataset in `folder`, in instance order."""
    found = []
    for sub in Path(folder).iterdir():
        m = TRACE_PARTITION.match(sub.name)
        if m and sub.is_dir() and (sub / PART).is_file():
            found.append((int(m.group(1)), sub / PART))
    return sorted(found)
