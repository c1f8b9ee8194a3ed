"""Writing what a run recorded: its signals file or a batch's instance folders, summary.csv
(one line per instance: swept values, status, metrics, final values) and run.json.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .runoptions import RunOptions


def write_results(rec: Any, stream: Any, plan: Any, out: Path, opts: RunOptions, units: dict[str, str],
                   info: dict, status: str, header: list[str]) -> None:
    """Finish the signals file (or write the batch's instance folders and summary.csv), then run.json."""
    from ..output.parquet import ParquetStream
    from ..output.writers import write_json, write_npz
    if stream is not None:
        if isinstance(stream, ParquetStream):
            stream.metadata = info  # how the run ended goes into the file's footer
        rec.close()
    elif plan.n > 1:
        if rec.keep:
            _write_batch_instances(rec, plan, out, opts, units, info)
        write_summary(out / "summary.csv", [dict(o) for o in plan.overrides], [status] * plan.n,
                       [final_row(rec, i) for i in range(plan.n)], header, metric_rows(info, plan.n))
    else:
        write_npz(rec, out / "signals.npz")
    write_json(info, out / "run.json")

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

def _write_batch_instances(rec: Any, plan: Any, out: Path, opts: RunOptions, units: dict[str, str],
                           info: dict) -> None:
    """One trace set per instance of a batch (instances/NNN/)."""
    from ..output.parquet import write_parquet
    from ..output.writers import write_csv, write_json, write_npz_instance
    for i in range(plan.n):
        folder = out / "instances" / f"{i:03d}"
        meta = {"diagram": str(opts.diagram), "diagram_path": str(Path(opts.diagram).resolve()),
                "name": plan.name, "sha256": info["sha256"], "instance": i, "overrides": dict(plan.overrides[i]),
                "params": plan.params[i], "columns": info["columns"], "units": units,
                "format": opts.format, "status": info["status"], "t_final": info["t_final"],
                "batch": "this instance ran in a batch of all instances: see ../../run.json"}
        if info.get("metrics"):
            meta["metrics"] = metric_rows(info, plan.n)[i]
        if opts.format == "parquet":
            write_parquet(rec, folder / "signals.parquet", units, meta, instance=i)
        elif opts.format == "npz":
            write_npz_instance(rec, folder / "signals.npz", instance=i)
        else:
            write_csv(rec, folder / "signals.csv", instance=i)
        write_json(meta, folder / "run.json")

def write_summary(path: Path, overrides: list[dict], statuses: list[str], finals: list[list[float]],
                   header: list[str], metrics: list[dict[str, Any]] | None = None) -> None:
    """summary.csv: instance, swept values, status, the diagram's metrics (engine/format/metrics.py), then
    the final value of every recorded column.
    The swept params come in the order they were given (--sweep options, sweep-file columns).
    Every row has every column: a value an instance did not compute (it did not run, or recorded
    nothing) is an empty field. Fields are CSV-quoted where needed (a vector value '[1, 2]')."""
    import csv
    from ..output.atomic import atomic_write
    names = list(dict.fromkeys(k for o in overrides for k in o))
    metrics = metrics or [{} for _ in overrides]
    metric_names = list(dict.fromkeys(k for m in metrics for k in m))
    finals_header = [f"final {c}" for c in header[1:]]
    metric_header = [f"metric {m}" if m in names or m in ("instance", "status") else m for m in metric_names]
    columns = ["instance"] + names + ["status"] + metric_header + finals_header

    def write(f: Any) -> None:
        out = csv.writer(f, lineterminator="\n")
        out.writerow(columns)
        for i, (o, st, final, m) in enumerate(zip(overrides, statuses, finals, metrics)):
            values = [repr(v) for v in final] if len(final) == len(finals_header) else [""] * len(finals_header)
            measured = [_cell(m[k]) if k in m else "" for k in metric_names]
            out.writerow([str(i)] + [str(o.get(n, "")) for n in names] + [st] + measured + values)
    atomic_write(path, write)

def _cell(value: Any) -> str:
    """A metric in summary.csv: the float's repr (it reads back exactly), or 'nan' for a run whose
    metric is not a number (run.json has null)."""
    return "nan" if value is None else repr(float(value))
