"""`blockrun run`: run a compiled diagram (or a sweep of it) into an output folder.

A single run streams its samples to ``signals.csv`` or ``signals.parquet`` (or keeps them for
``signals.npz``) and writes ``run.json``. A sweep of up to `ONE_BY_ONE_MAX` instances runs
them one after another as scalar runs, each with its own progress line, files and status
(a failing instance does not stop the others); a larger sweep runs as one batch in which
every instance steps together. Either way each instance gets ``instances/NNN/`` and the
sweep gets ``summary.csv`` (swept values, status and final values, one line per instance).

SIGINT and SIGTERM ask a run to stop at the next chunk boundary, so every sample computed
so far is written and run.json says the run was interrupted.
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import math
import platform
import signal
import sys
import time
import warnings
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any, Iterator

from ..base import limits
from ..output import outdir
from ..base.errors import DiagramError, Location, OutputError, SimulationFault

EXIT_OK, EXIT_RUNTIME, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
#: Sweeps up to this size run instance by instance. Measured on quad_fl (fused backend, CPU
#: time, compile included): 4 instances of a 5 s flight take 0.48 s one by one vs 3.44 s as a
#: batch; 2 s flights: 16 instances 1.09 vs 1.48 s, 32: 2.16 vs 1.66 s, 64: 4.46 vs 2.03 s.
#: One by one also gives each instance its own progress line and status.
ONE_BY_ONE_MAX = 20
#: Bytes one recorded value takes in each format (CSV: 17 significant digits, sign, exponent, comma).
BYTES_PER_VALUE = {"csv": 24, "npz": 8, "parquet": 8}


def version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


def versions(fmt: str = "csv") -> dict[str, str]:
    out = {"blockrun": version("blockrun"), "python": platform.python_version(),
           "numpy": version("numpy"), "networkx": version("networkx"),
           "pydantic": version("pydantic"), "pyyaml": version("PyYAML")}
    if fmt == "parquet":
        out["pyarrow"] = version("pyarrow")
    return out


def seeds(plan: Any) -> dict[str, Any]:
    """The random seed of every block that has one (sensor noise), by block path; a seed that
    differs between batch instances is listed per instance."""
    import numpy as np
    found: dict[str, Any] = {}
    for nd in plan.nodes:
        if "seed" in type(nd.block.params).model_fields:
            value = getattr(nd.p, "seed", None)
            arr = np.asarray(nd.block.params.seed if value is None else value).reshape(-1)
            found[nd.path] = int(arr[0]) if np.all(arr == arr[0]) else [int(v) for v in arr]
    return found


def _size_text(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.3g} {unit}" if unit != "bytes" else f"{int(n)} bytes"
        n /= 1000
    return ""  # unreachable


def check_output_size(d: Any, plans: list[Any], args: argparse.Namespace) -> None:
    """Refuse runs whose recorded output would exceed the 'output_bytes' limit (unless --force)."""
    from ..output.recording import Recording
    plan = plans[0]
    columns = len(Recording(plan).header())
    instances = sum(p.n for p in plans)
    if not traces_kept(args):
        return  # only summary.csv and run.json are written
    per_row = columns * instances * BYTES_PER_VALUE[args.format]
    rows = plan.n_steps // args.record_every + 2
    limit = limits.get("output_bytes")
    if rows * per_row <= limit:
        return
    fits = max(limit // per_row - 2, 1)
    k = -(-plan.n_steps // fits)
    shape = f"{rows:,} rows x {columns} columns" + (f" x {instances} instances" if instances > 1 else "")
    raise DiagramError(f"the run would record about {_size_text(rows * per_row)} ({shape} as {args.format}), "
                       f"more than the limit 'output_bytes' of {_size_text(limit)}",
                       d.record_loc or d.loc,
                       hint=f"record every K-th step with --record-every {k} (or more), record fewer signals, "
                            f"or pass --force to write it anyway (or raise it: --limit output_bytes=N)")


def simulation_for(plan: Any, backend: str) -> Any:
    if backend in ("numba", "c"):
        from ..plan.codegen import CodeTooLarge
        from ..backends.numba_backend import BackendUnavailable, NumbaSimulation
        from ..backends.c_backend import CSimulation
        try:
            with _cache_warnings_to_stderr():
                return (CSimulation if backend == "c" else NumbaSimulation)(plan)
        except (BackendUnavailable, CodeTooLarge) as exc:
            raise DiagramError(f"--backend {backend}: {exc}", Location("<command line>"),
                               hint="use --backend fused (the default)") from None
    if backend == "fused":
        from ..plan.codegen import CodeTooLarge
        from ..backends.fused import FusedSimulation
        try:
            return FusedSimulation(plan)
        except CodeTooLarge as exc:  # wide signals: the interpreter's numpy is the fast way
            print(f"note: {exc}: running the interpreter (--backend interpreted)", file=sys.stderr)
    from ..backends.simulation import Simulation
    return Simulation(plan)


@contextlib.contextmanager
def _cache_warnings_to_stderr() -> Iterator[None]:
    """Print a `CacheWarning` (an unsafe cache folder not used) as ``warning: ...`` on stderr,
    even with --quiet: it explains a slower start and may reveal an attack. Other warnings
    pass on as they came."""
    from ..backends.cachedir import CacheWarning

    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CacheWarning)  # each is given once per process anyway
            yield
    finally:  # also when the backend turns out to be unavailable
        for w in caught:
            if issubclass(w.category, CacheWarning):
                print(f"warning: {w.message}", file=sys.stderr)
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[list[str]]:
    """Collect SIGINT/SIGTERM instead of dying: the run polls the list between chunks."""
    requested: list[str] = []

    def on_signal(signum: int, frame: Any) -> None:
        requested.append(signal.Signals(signum).name)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield requested
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


@dataclass
class Outcome:
    """How one run (a single instance, or a batch) ended, and what it wrote."""

    status: str          # ok | failed | interrupted
    message: str
    code: int
    info: dict
    rec: Any
    sim: Any
    wall: float
    write_error: OutputError | None = None  # writing the output failed (nothing of it is kept)


def run_info(args: argparse.Namespace, d: Any, plan: Any, header: list[str], units: dict[str, str]) -> dict:
    """What run.json says about a run that is known before it starts (the rest is added at the end)."""
    return {
        "diagram": str(args.diagram), "diagram_path": str(Path(args.diagram).resolve()), "name": plan.name,
        "sha256": hashlib.sha256(d.source_text.encode()).hexdigest(),
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "t_end": plan.t_end, "dt": plan.dt, "solver": plan.solver.name, "batch": plan.n,
        "backend": args.backend,
        "params": {k: v for k, v in plan.params[0].items()}, "overrides": dict(plan.overrides[0]),
        "record_every": args.record_every, "on_fault": args.on_fault,
        "instances": [dict(o) for o in plan.overrides] if plan.n > 1 else None,
        "monte_carlo": getattr(args, "monte_carlo_info", None),
        "columns": header, "units": units, "format": args.format, "seeds": seeds(plan),
        "limits": {k: v for k, v in limits.current().items() if v != limits.LIMITS[k].default},
        "versions": versions(args.format), "platform": platform.platform(),
    }


def run_plan(args: argparse.Namespace, d: Any, plan: Any, out: Path, requested: list[str],
             label: str = "", extra_info: dict | None = None, drive: Any = None) -> Outcome:
    """Run `plan` and write its signals (one instance) or instance folders (a batch) and run.json
    into `out` (a private folder, see outdir.py). A failed write stops the run and is returned
    in `Outcome.write_error`, its partial files removed. `drive(sim, rec, progress, stop)`, when
    given, does the stepping instead of ``sim.run`` (the replay of a live flight's stick trace)."""
    from ..output.progress import progress_for
    from ..output.recording import CsvStream, ParquetStream, Recording
    from ..base.units import header_units, record_units
    sim = simulation_for(plan, args.backend)
    header = Recording(plan).header()
    units = header_units(header, record_units(plan))
    static = dict(run_info(args, d, plan, header, units), **(extra_info or {}))
    static["backend"] = getattr(sim, "backend", args.backend)  # what runs (wide signals: the interpreter)
    streamed = plan.n == 1 and args.format in ("csv", "parquet")
    stream: Any = None
    status, message, code = "ok", "", EXIT_OK
    write_error: OutputError | None = None
    t0 = time.perf_counter()
    try:
        if streamed:
            target = out / f"signals.{args.format}"
            stream = CsvStream(target, header) if args.format == "csv" else ParquetStream(target, header, units, static)
    except OutputError as exc:
        write_error = exc
    rec = Recording(plan, stream, keep=traces_kept(args))
    if d.metrics:
        from ..format.metrics import MetricsAccumulator
        rec.metrics = MetricsAccumulator(d.metrics, plan)
    if write_error is None:
        bar = progress_for(sys.stderr, plan.dt, quiet=args.quiet, start=sim.k, label=label)
        try:
            if drive is not None:
                drive(sim, rec, bar, lambda: bool(requested))
            else:
                sim.run(recording=rec, progress=bar, stop=lambda: bool(requested),
                        record_every=args.record_every, on_fault=args.on_fault)
        except SimulationFault as exc:
            status, message, code = "failed", exc.format(), EXIT_RUNTIME
        except OutputError as exc:
            write_error = exc
        finally:
            if bar is not None:
                bar.close()
    if requested and status == "ok" and write_error is None:
        status, message, code = "interrupted", f"interrupted by {requested[0]}", EXIT_INTERRUPTED
    wall = time.perf_counter() - t0
    if rec.metrics is not None:
        try:
            rec.flush()
        except OutputError as exc:
            write_error = write_error or exc
        static["metrics"] = _metric_info(rec, plan.n)
    info = dict(static, status=status, message=message, t_final=rec.last_time, steps=sim.k,
                faults=getattr(sim, "faults", 0),
                first_fault=getattr(sim, "first_fault", None) and sim.first_fault.format(),
                rows=len(rec), wall_time_s=round(wall, 6))
    if write_error is None:
        try:
            _write_results(rec, stream, plan, out, args, units, info, status, header)
        except OutputError as exc:
            write_error = exc
    if write_error is not None:
        if stream is not None:
            stream.abort()
        info.update(status="failed", message=write_error.format())
        return Outcome("failed", write_error.format(), EXIT_RUNTIME, info, rec, sim, wall, write_error)
    return Outcome(status, message, code, info, rec, sim, wall)


def _write_results(rec: Any, stream: Any, plan: Any, out: Path, args: argparse.Namespace, units: dict[str, str],
                   info: dict, status: str, header: list[str]) -> None:
    """Finish the signals file (or write the batch's instance folders and summary.csv), then run.json."""
    from ..output.recording import ParquetStream, write_json, write_npz
    if stream is not None:
        if isinstance(stream, ParquetStream):
            stream.metadata = info  # how the run ended goes into the file's footer
        rec.close()
    elif plan.n > 1:
        if rec.keep:
            _write_batch_instances(rec, plan, out, args, units, info)
        _write_summary(out / "summary.csv", [dict(o) for o in plan.overrides], [status] * plan.n,
                       [_final_row(rec, i) for i in range(plan.n)], header, _metric_rows(info, plan.n))
    else:
        write_npz(rec, out / "signals.npz")
    write_json(info, out / "run.json")


def _metric_info(rec: Any, n: int) -> dict[str, Any]:
    """run.json's metrics: a number per metric (a list of one per instance for a batch); NaN as null."""
    def plain(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None
    values = rec.metrics.values()
    return {k: plain(v[0]) if n == 1 else [plain(x) for x in v] for k, v in values.items()}


def _metric_rows(info: dict, n: int) -> list[dict[str, Any]]:
    """Per instance, the metrics' values from a run's info (an empty dict per instance without)."""
    metrics = info.get("metrics") or {}
    if n == 1:
        return [dict(metrics)]
    return [{k: v[i] for k, v in metrics.items()} for i in range(n)]


def _final_row(rec: Any, instance: int = 0) -> list[float]:
    if not rec.keep:
        rec.flush()
        return [float(v) for v in rec.last_rows[instance]] if rec.last_rows is not None else []
    table = rec.table(instance) if rec.stream is None else None
    if table is not None:
        return [float(v) for v in table[-1, 1:]] if len(table) else []
    return [float(v) for v in rec.last_row[1:]] if rec.last_row is not None else []


def _write_batch_instances(rec: Any, plan: Any, out: Path, args: argparse.Namespace, units: dict[str, str],
                           info: dict) -> None:
    """One trace set per instance of a batch (instances/NNN/)."""
    from ..output.recording import write_csv, write_json, write_npz_instance, write_parquet
    for i in range(plan.n):
        folder = out / "instances" / f"{i:03d}"
        meta = {"diagram": str(args.diagram), "diagram_path": str(Path(args.diagram).resolve()),
                "name": plan.name, "sha256": info["sha256"], "instance": i, "overrides": dict(plan.overrides[i]),
                "params": plan.params[i], "columns": info["columns"], "units": units,
                "format": args.format, "status": info["status"], "t_final": info["t_final"],
                "batch": "this instance ran in a batch of all instances: see ../../run.json"}
        if info.get("metrics"):
            meta["metrics"] = _metric_rows(info, plan.n)[i]
        if args.format == "parquet":
            write_parquet(rec, folder / "signals.parquet", units, meta, instance=i)
        elif args.format == "npz":
            write_npz_instance(rec, folder / "signals.npz", instance=i)
        else:
            write_csv(rec, folder / "signals.csv", instance=i)
        write_json(meta, folder / "run.json")


def _write_summary(path: Path, overrides: list[dict], statuses: list[str], finals: list[list[float]],
                   header: list[str], metrics: list[dict[str, Any]] | None = None) -> None:
    """summary.csv: instance, swept values, status, the diagram's metrics (engine/format/metrics.py), then
    the final value of every recorded column.
    The swept params come in the order they were given (--sweep options, sweep-file columns).
    Every row has every column: a value an instance did not compute (it did not run, or recorded
    nothing) is an empty field. Fields are CSV-quoted where needed (a vector value '[1, 2]')."""
    import csv
    from ..output.recording import _atomic_write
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
    _atomic_write(path, write)


def _cell(value: Any) -> str:
    """A metric in summary.csv: the float's repr (it reads back exactly), or 'nan' for a run whose
    metric is not a number (run.json has null)."""
    return "nan" if value is None else repr(float(value))


def _report(outcome: Outcome, folder: outdir.OutputFolder, args: argparse.Namespace, plan: Any, what: str) -> None:
    """What a run prints: its fault or interruption (and what was kept), or a one-line summary."""
    sim, rec, wall, out = outcome.sim, outcome.rec, outcome.wall, folder.out
    if getattr(sim, "faults", 0) and not args.quiet:
        print(f"warning: {sim.faults} recorded steps had NaN or Inf values; the first: "
              f"{sim.first_fault.format().splitlines()[0]}", file=sys.stderr)
    if outcome.status != "ok":
        print(outcome.message, file=sys.stderr)
        last = rec.last_time if rec.last_time is not None else sim.t
        print(f"note: kept the {len(rec)} samples recorded up to t = {last:.9g} s in {out}/", file=sys.stderr)
        if folder.previous == "ok":
            print(f"note: this replaced the results of an earlier successful run in {out}/", file=sys.stderr)
    elif not args.quiet:
        rate = sim.k / wall if wall > 0 else float("inf")
        print(f"{plan.name}: {sim.k} steps to t = {sim.t:g} s in {wall:.3f} s "
              f"({rate:,.0f} steps/s, {plan.t_end / wall if wall > 0 else float('inf'):,.1f}x real time); "
              + what)
        metrics = outcome.info.get("metrics") or {}
        if metrics and plan.n == 1:
            print("metrics: " + ", ".join(f"{k} = {'nan' if v is None else f'{v:.6g}'}" for k, v in metrics.items()))


def _failed_writing(folder: outdir.OutputFolder, error: OutputError, info: dict) -> int:
    """A write failed: remove every partial file; keep the earlier results in --out as they were
    or, where there were none, leave a run.json there that says the run failed."""
    folder.discard()
    message = error.format(folder.shown(error.path))
    print(message, file=sys.stderr)
    out = folder.out
    if folder.had_results:
        print(f"note: nothing of this run was kept; the earlier results in {out}/ are unchanged", file=sys.stderr)
        return EXIT_RUNTIME
    from ..output.recording import write_json
    try:
        folder.restart()
        write_json(dict(info, status="failed", message=message), folder.work / "run.json")
        folder.commit()
        print(f"note: the partial output was removed; {out}/run.json says the run failed", file=sys.stderr)
    except (OutputError, OSError):
        folder.discard()
        print(f"note: the partial output was removed; nothing could be written to {out}/", file=sys.stderr)
    return EXIT_RUNTIME


def _commit(folder: outdir.OutputFolder) -> int | None:
    """Put the finished folder in place; EXIT_RUNTIME (after saying why) if that fails."""
    try:
        folder.commit()
    except OutputError as exc:
        print(exc.format(), file=sys.stderr)
        return EXIT_RUNTIME
    return None


def _prepare(out: Path) -> outdir.OutputFolder:
    folder = outdir.prepare(out)
    for note in folder.notes:
        print(note, file=sys.stderr)
    return folder


def run_single(args: argparse.Namespace, d: Any, plan: Any, out: Path, *, drive: Any = None,
               extra_info: dict | None = None, what: str = "") -> int:
    """One run into `out` (`drive` and `extra_info` as for `run_plan`; `what` is added to the
    summary line)."""
    folder = _prepare(out)
    try:
        # signals that come while the figures are drawn or the folder is put in place wait for it
        with stop_on_signals() as requested:
            outcome = run_plan(args, d, plan, folder.work, requested, drive=drive, extra_info=extra_info)
            if outcome.write_error is not None:
                return _failed_writing(folder, outcome.write_error, outcome.info)
            figures, plot_error = None, None
            if args.plot:
                try:
                    figures = _plot_outcome(args, d, plan, outcome, folder)
                except (DiagramError, OutputError) as exc:  # the run's results are kept all the same
                    plot_error = exc
            failed = _commit(folder)
    finally:
        folder.discard()
    _report(outcome, folder, args, plan, f"wrote {out}/signals.{args.format} and run.json{what}")
    if plot_error is not None:
        raise _shown(plot_error, folder)
    if figures is not None:
        figures()
    return failed if failed is not None else outcome.code


def _shown(error: Exception, folder: outdir.OutputFolder) -> Exception:
    """`error` naming the final path of a file it names in the private folder."""
    if isinstance(error, OutputError):
        error.path = str(folder.shown(error.path))
    return error


def _plot_outcome(args: argparse.Namespace, d: Any, plan: Any, outcome: Outcome, folder: outdir.OutputFolder,
                  where: Path | None = None, what: str = "") -> Any:
    """--plot: the diagram's figures of one run (what it recorded, also if it failed) into `where`
    (default the run's folder). Returns what to print once the folder is in place."""
    from ..output.plotting import from_recording, plot_run, read_signals
    rec = outcome.rec
    if not len(rec):
        return (lambda: None) if args.quiet else (
            lambda: print("note: nothing was recorded, so there is nothing to plot", file=sys.stderr))
    where = where or folder.work
    signals = read_signals(where / f"signals.{args.format}") if rec.stream is not None else from_recording(rec)
    signals.units = dict(outcome.info["units"])
    paths = [folder.shown(p) for p in plot_run(d.plots, signals, where, args.plot_format, plan.name + what)]

    def report() -> None:
        if not args.quiet:
            print(f"{plan.name}{what}: wrote {len(paths)} figure{'s' * (len(paths) != 1)}: "
                  + ", ".join(str(p) for p in paths))
    return report


def traces_kept(args: argparse.Namespace) -> bool:
    """Whether a run writes its instances' signals: always, except a Monte Carlo run without
    --keep-traces (its summary.csv, metrics and run.json are what it is for)."""
    return not getattr(args, "monte_carlo", 0) or bool(getattr(args, "keep_traces", False))


def run_batch(args: argparse.Namespace, d: Any, plan: Any, out: Path) -> int:
    folder = _prepare(out)
    try:
        with stop_on_signals() as requested:
            outcome = run_plan(args, d, plan, folder.work, requested, label=f"{plan.n} instances (batch) ",
                               extra_info={"mode": "batch"})
            if outcome.write_error is not None:
                return _failed_writing(folder, outcome.write_error, outcome.info)
            failed = _commit(folder)
    finally:
        folder.discard()
    wrote = f"wrote {plan.n} instances to {out}/instances/, " if traces_kept(args) else \
        f"ran {plan.n} instances (no traces without --keep-traces); wrote "
    _report(outcome, folder, args, plan, wrote + f"{out}/summary.csv and run.json")
    _plot_note(args, out)
    return failed if failed is not None else outcome.code


def run_one_by_one(args: argparse.Namespace, d: Any, plans: list[Any], instances: list[dict], out: Path) -> int:
    """Each sweep instance as its own scalar run into instances/NNN/, then summary.csv and run.json."""
    from ..output.recording import Recording, write_json
    folder = _prepare(out)
    n = len(plans)
    statuses, finals, outcomes, figures = ["not run"] * n, [[] for _ in range(n)], [], []
    measured: list[dict[str, Any]] = [{} for _ in range(n)]
    plot_error: Exception | None = None
    t0 = time.perf_counter()
    try:
        with stop_on_signals() as requested:
            for i, plan in enumerate(plans):
                if requested:
                    break
                where = folder.work / "instances" / f"{i:03d}"
                outcome = run_plan(args, d, plan, where, requested, label=f"instance {i + 1}/{n} ",
                                   extra_info={"instance": i, "sweep": dict(instances[i])})
                if outcome.write_error is not None:  # a full disk fails every later instance too
                    statuses[i] = "failed"
                    return _failed_writing(folder, outcome.write_error, _sweep_info(outcome.info, instances, plans,
                                                                                    statuses, "", 0.0))
                outcomes.append(outcome)
                statuses[i], finals[i] = outcome.status, _final_row(outcome.rec)
                measured[i] = _metric_rows(outcome.info, 1)[0]
                if args.plot and plot_error is None:
                    try:
                        figures.append(_plot_outcome(args, d, plan, outcome, folder, where,
                                                     f" ({_describe(instances[i])})"))
                    except (DiagramError, OutputError) as exc:  # the runs go on; the error comes at the end
                        plot_error = exc
                if outcome.status == "failed":
                    print(f"instance {i} ({_describe(instances[i])}): {outcome.message}", file=sys.stderr)
                elif outcome.status == "ok" and not args.quiet and sys.stderr.isatty():
                    print(f"instance {i + 1}/{n} ({_describe(instances[i])}): ok, t = {outcome.sim.t:g} s in "
                          f"{outcome.wall:.2f} s", file=sys.stderr)
            header = Recording(plans[0]).header()
            wall = time.perf_counter() - t0
            failed = [i for i, s in enumerate(statuses) if s == "failed"]
            interrupted = "interrupted" in statuses or "not run" in statuses
            status = "interrupted" if interrupted else ("failed" if failed else "ok")
            message = (f"interrupted by {requested[0]}" if requested else
                       f"instances {', '.join(map(str, failed))} failed" if failed else "")
            first = outcomes[0].info if outcomes else _static_info(args, d, plans[0])
            info = _sweep_info(first, instances, plans, statuses, message, wall, status)
            try:
                _write_summary(folder.work / "summary.csv", instances, statuses, finals, header, measured)
                write_json(info, folder.work / "run.json")
            except OutputError as exc:
                return _failed_writing(folder, exc, dict(info, statuses=statuses))
            commit_failed = _commit(folder)
    finally:
        folder.discard()
    for report in figures:
        report()
    done = sum(s == "ok" for s in statuses)
    if status == "interrupted":
        print(f"{info['message']}: {done} of {n} instances finished; kept what each recorded in "
              f"{out}/instances/", file=sys.stderr)
    elif failed:
        print(f"note: {len(failed)} of {n} instances failed (see {out}/summary.csv); the others ran to the end",
              file=sys.stderr)
    elif not args.quiet:
        steps = sum(o.sim.k for o in outcomes)
        print(f"{plans[0].name}: {n} instances one by one, {steps} steps in {wall:.3f} s; wrote {out}/instances/, "
              f"{out}/summary.csv and run.json")
    if status != "ok" and folder.previous == "ok":
        print(f"note: this replaced the results of an earlier successful run in {out}/", file=sys.stderr)
    if plot_error is not None:
        raise _shown(plot_error, folder)
    if commit_failed is not None:
        return commit_failed
    return EXIT_INTERRUPTED if status == "interrupted" else (EXIT_RUNTIME if failed else EXIT_OK)


def _static_info(args: argparse.Namespace, d: Any, plan: Any) -> dict:
    """run.json's description of a plan that did not run."""
    from ..output.recording import Recording
    from ..base.units import header_units, record_units
    header = Recording(plan).header()
    return run_info(args, d, plan, header, header_units(header, record_units(plan)))


def _sweep_info(first: dict, instances: list[dict], plans: list[Any], statuses: list[str], message: str,
                wall: float, status: str = "failed") -> dict:
    """The sweep's run.json, from the first instance's and the statuses of all."""
    info = {k: first[k] for k in ("diagram", "diagram_path", "name", "sha256", "started", "t_end", "dt", "solver",
                                  "backend", "record_every", "on_fault", "columns", "units", "format",
                                  "limits", "versions", "platform", "monte_carlo")}
    info.update(status=status, mode="one by one", batch=len(plans), instances=[dict(o) for o in instances],
                statuses=statuses, params=first["params"], overrides=dict(plans[0].overrides[0]),
                message=message, wall_time_s=round(wall, 6))
    return info


def _describe(overrides: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in overrides.items())


def _plot_note(args: argparse.Namespace, out: Path) -> None:
    if args.plot:
        print(f"note: --plot draws single runs and sweeps run one by one (up to {ONE_BY_ONE_MAX} "
              f"instances); plot an instance of this batch with 'blockrun plot {out}/instances/000'",
              file=sys.stderr)
