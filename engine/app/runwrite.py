"""Writing what a run recorded: its signals file or a batch's traces (instance folders, the
traces/ Parquet dataset), summary.csv and summary.parquet (one line per instance: swept values,
status, metrics, final values) and run.json.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .runoptions import RunOptions


def write_results(rec: Any, stream: Any, plan: Any, out: Path, opts: RunOptions, units: dict[str, str],
                   info: dict, status: str, header: list[str]) -> None:
    """Finish the signals file (or write the batch's traces, summary.csv and summary.parquet), then run.json."""
    from ..output.parquet import ParquetStream
    from ..output.writers import write_json, write_npz
    if stream is not None:
        if isinstance(stream, ParquetStream):
            stream.metadata = info  # how the run ended goes into the file's footer
        rec.close()
    elif plan.n > 1:
        dataset = opts.trace_dataset and rec.keep and _dataset_possible()
        if dataset:
            from ..output.traceset import TRACES, write_part
            for i in range(plan.n):
                write_part(out / TRACES, i, header, rec.table(i), units, instance_meta(opts, plan, info, units, i, True))
        folders = rec.keep and (opts.instance_folders or not dataset)
        if folders:
            _write_batch_instances(rec, plan, out, opts, units, info)
        missing = write_summary(out / "summary.csv", [dict(o) for o in plan.overrides], [status] * plan.n,
                                [final_row(rec, i) for i in range(plan.n)], header, metric_rows(info, plan.n))
        info["outputs"] = outputs_info(opts, missing, folders, dataset)
    else:
        write_npz(rec, out / "signals.npz")
    write_json(info, out / "run.json")

def _dataset_possible() -> bool:
    from ..output.parquet import pyarrow_missing
    return pyarrow_missing() is None

def outputs_info(opts: RunOptions, missing: str | None, folders: bool, dataset: bool) -> dict[str, Any]:
    """run.json's ``outputs`` of a batch or sweep: which of summary.csv, summary.parquet,
    instances/NNN/ and the traces/ dataset it wrote, and why one is missing."""
    out: dict[str, Any] = {"summary.csv": True, "summary.parquet": missing is None,
                           "instances": f"instances/NNN/signals.{opts.format}" if folders else None,
                           "traces": "traces/instance=K/part-0.parquet (Hive-partitioned Parquet dataset)"
                           if dataset else None}
    if missing is not None:
        out["missing"] = f"summary.parquet{' and traces/' if opts.trace_dataset else ''} not written: {missing}"
    return out

def metric_info(rec: Any, n: int) -> dict[str, Any]:
    """run.json's metrics: a number per metric (a list of one per instance for a batch); NaN as null."""
    def plain(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None
    values = rec.metrics.values()
    return {k: plain(v[0]) if n == 1 else [plain(x) for x in v] for k, v in values.items()}

def metric_rows(info: dict, n: int) -> list[dict[str, Any]]:
    """Per instance, the metrics' values from a run's info (an empty dict per instance without)."""
    metrics = info.get("metrics") or {}
    if n == 1:
        return [dict(metrics)]
    return [{k: v[i] for k, v in metrics.items()} for i in range(n)]

def final_row(rec: Any, instance: int = 0) -> list[float]:
    if not rec.keep:
        rec.flush()
        return [float(v) for v in rec.last_rows[instance]] if rec.last_rows is not None else []
    table = rec.table(instance) if rec.stream is None else None
    if table is not None:
        return [float(v) for v in table[-1, 1:]] if len(table) else []
    return [float(v) for v in rec.last_row[1:]] if rec.last_row is not None else []

def instance_meta(opts: RunOptions, plan: Any, info: dict, units: dict[str, str], i: int,
                  part: bool = False) -> dict[str, Any]:
    """What an instance's own run.json (or, `part`, its part of the traces/ dataset) says about it."""
    meta = {"diagram": str(opts.diagram), "diagram_path": str(Path(opts.diagram).resolve()),
            "name": plan.name, "sha256": info["sha256"], "instance": i, "overrides": dict(plan.overrides[i]),
            "params": plan.params[i], "columns": info["columns"], "units": units,
            "status": info["status"], "t_final": info["t_final"]}
    if not part:
        meta.update(format=opts.format, batch="this instance ran in a batch of all instances: see ../../run.json")
    if info.get("metrics"):
        meta["metrics"] = metric_rows(info, plan.n)[i]
    return meta

def _write_batch_instances(rec: Any, plan: Any, out: Path, opts: RunOptions, units: dict[str, str],
                           info: dict) -> None:
    """One trace set per instance of a batch (instances/NNN/)."""
    from ..output.parquet import write_parquet
    from ..output.writers import write_csv, write_json, write_npz_instance
    from ..backends.csvtext import formatter as csv_formatter
    for i in range(plan.n):
        folder = out / "instances" / f"{i:03d}"
        meta = instance_meta(opts, plan, info, units, i)
        if opts.format == "parquet":
            write_parquet(rec, folder / "signals.parquet", units, meta, instance=i)
        elif opts.format == "npz":
            write_npz_instance(rec, folder / "signals.npz", instance=i)
        else:
            write_csv(rec, folder / "signals.csv", instance=i, lines=csv_formatter())
        write_json(meta, folder / "run.json")

def write_summary(path: Path, overrides: list[dict], statuses: list[str], finals: list[list[float]],
                   header: list[str], metrics: list[dict[str, Any]] | None = None) -> str | None:
    """summary.csv: instance, swept values, status, the diagram's metrics (engine/format/metrics.py), then
    the final value of every recorded column; and summary.parquet beside it, the same columns in the
    same order, typed (`summary_columns`), when pyarrow is installed. Returns None, or why
    summary.parquet was not written (pyarrow is missing: no error, summary.csv is all there is).
    The swept params come in the order they were given (--sweep options, sweep-file columns).
    Every row has every column: a value an instance did not compute (it did not run, or recorded
    nothing) is an empty field (a null in Parquet). Fields are CSV-quoted where needed (a vector value '[1, 2]')."""
    import csv
    from ..output.atomic import atomic_write
    from ..output.parquet import pyarrow_missing, write_table_parquet
    names = list(dict.fromkeys(k for o in overrides for k in o))
    metrics = metrics or [{} for _ in overrides]
    metric_names = list(dict.fromkeys(k for m in metrics for k in m))
    finals_header = [f"final {c}" for c in header[1:]]
    metric_header = [f"metric {m}" if m in names or m in ("instance", "status") else m for m in metric_names]
    columns = ["instance"] + names + ["status"] + metric_header + finals_header
    rows = []
    for i, (o, st, final, m) in enumerate(zip(overrides, statuses, finals, metrics)):
        values = [repr(v) for v in final] if len(final) == len(finals_header) else [""] * len(finals_header)
        measured = [_cell(m[k]) if k in m else "" for k in metric_names]
        rows.append([str(i)] + [str(o.get(n, "")) for n in names] + [st] + measured + values)

    def write(f: Any) -> None:
        out = csv.writer(f, lineterminator="\n")
        out.writerow(columns)
        out.writerows(rows)
    atomic_write(path, write)
    missing = pyarrow_missing()
    if missing is None:
        kinds = ["int64"] + [_swept_kind(n, [r[1 + j] for r in rows]) for j, n in enumerate(names)] + ["string"] \
            + ["float64"] * (len(metric_header) + len(finals_header))
        write_table_parquet(path.with_suffix(".parquet"), summary_columns(columns, kinds, rows))
    return missing

def _swept_kind(name: str, cells: list[str]) -> str:
    """A swept or drawn param's column type in summary.parquet: int64 for a seed (``seed``,
    ``sens.seed``), float64 when every value is a number, else string (the text as given: a
    vector ``[1, 2]``, an expression ``deg(30)``)."""
    given = [c for c in cells if c != ""]
    if name.split(".")[-1] == "seed" and all(_parses(int, c) and -2 ** 63 <= int(c) < 2 ** 63 for c in given):
        return "int64"
    return "float64" if all(_parses(float, c) for c in given) else "string"

def _parses(kind: Any, text: str) -> bool:
    try:
        kind(text)
    except ValueError:
        return False
    return True

def summary_columns(columns: list[str], kinds: list[str], rows: list[list[str]]) -> list[tuple[str, str, list]]:
    """summary.csv's cells as typed columns (name, kind, values); an empty cell is a null."""
    convert = {"int64": int, "float64": float, "string": str}
    return [(name, kind, [None if r[j] == "" else convert[kind](r[j]) for r in rows])
            for j, (name, kind) in enumerate(zip(columns, kinds))]

def _cell(value: Any) -> str:
    """A metric in summary.csv: the float's repr (it reads back exactly), or 'nan' for a run whose
    metric is not a number (run.json has null)."""
    return "nan" if value is None else repr(float(value))
