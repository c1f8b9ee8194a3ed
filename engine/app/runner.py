"""`blockrun run`: run a compiled diagram (or a sweep of it) into an output folder.

A single run streams its samples to ``signals.csv`` or ``signals.parquet`` (or keeps them for
``signals.npz``) and writes ``run.json``. A sweep of up to `ONE_BY_ONE_MAX` instances runs
them one after another as scalar runs (`blockrun.engine.app.sweeprun`), each with its own
progress line, files and status (a failing instance does not stop the others); a larger
sweep runs as one batch in which every instance steps together. Either way each instance gets ``instances/NNN/`` and the
sweep gets ``summary.csv`` (swept values, status and final values, one line per instance).

SIGINT and SIGTERM ask a run to stop at the next chunk boundary, so every sample computed
so far is written and run.json says the run was interrupted.

What to run and write comes in a `RunOptions` (`blockrun.engine.app.runoptions`), never in
the command line's parsed arguments.
"""
from __future__ import annotations

import contextlib
import signal
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from ..base import limits
from ..base.errors import DiagramError, Location, OutputError, SimulationFault
from ..output import outdir
from .runinfo import run_info, seeds
from .runoptions import RunOptions
from .runwrite import metric_info, write_results

EXIT_OK, EXIT_RUNTIME, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
#: Sweeps up to this size run instance by instance. Measured on quad_fl (fused backend, CPU
#: time, compile included): 4 instances of a 5 s flight take 0.48 s one by one vs 3.44 s as a
#: batch; 2 s flights: 16 instances 1.09 vs 1.48 s, 32: 2.16 vs 1.66 s, 64: 4.46 vs 2.03 s.
#: One by one also gives each instance its own progress line and status.
ONE_BY_ONE_MAX = 20
#: Bytes one recorded value takes in each format (CSV: 17 significant digits, sign, exponent, comma).
BYTES_PER_VALUE = {"csv": 24, "npz": 8, "parquet": 8}


def _size_text(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.3g} {unit}" if unit != "bytes" else f"{int(n)} bytes"
        n /= 1000
    return ""  # unreachable

def check_output_size(d: Any, plans: list[Any], opts: RunOptions, instances: int | None = None) -> None:
    """Refuse runs whose recorded output would exceed the 'output_bytes' limit (unless --force);
    `instances`: how many instances like `plans[0]` run (default: those of `plans`)."""
    from ..output.recording import Recording
    plan = plans[0]
    columns = len(Recording(plan).header())
    instances = sum(p.n for p in plans) if instances is None else instances
    if not opts.keep_traces:
        return  # only summary.csv and run.json are written
    per_row = columns * instances * BYTES_PER_VALUE[opts.format]
    rows = plan.n_steps // opts.record_every + 2
    limit = limits.get("output_bytes")
    if rows * per_row <= limit:
        return
    fits = max(limit // per_row - 2, 1)
    k = -(-plan.n_steps // fits)
    shape = f"{rows:,} rows x {columns} columns" + (f" x {instances} instances" if instances > 1 else "")
    raise DiagramError(f"the run would record about {_size_text(rows * per_row)} ({shape} as {opts.format}), "
                       f"more than the limit 'output_bytes' of {_size_text(limit)}",
                       d.record_loc or d.loc,
                       hint=f"record every K-th step with --record-every {k} (or more), record fewer signals, "
                            f"or pass --force to write it anyway (or raise it: --limit output_bytes=N)")

def simulation_for(plan: Any, backend: str, generated: Any = None, quiet: bool = False) -> Any:
    """The backend's simulation of `plan`; `generated`, when given, is its code already at hand
    (the compile cache's `Compiled`: `code` the fused code, `c` the C code or why it has none,
    `numba` the numba module's source; a None attribute is generated here). ``auto`` runs C
    where it can (engine/backends/auto.py), else fused; a C build that fails says why on stderr
    (unless `quiet`) and runs fused."""
    code, c_code, numba_source = (getattr(generated, k, None) for k in ("code", "c", "numba"))
    if backend == "auto":
        from ..backends.auto import c_simulation

        def warn(message: str) -> None:
            if not quiet:
                print(f"warning: {message}", file=sys.stderr)
        with cache_warnings_to_stderr():
            sim = c_simulation(plan, c_code, warn=warn)
        if sim is not None:
            return sim
        backend = "fused"
    if backend in ("numba", "c"):
        from ..plan.sizecheck import CodeTooLarge
        from ..backends.numba_backend import BackendUnavailable, NumbaSimulation, compile_numba
        from ..backends.c_backend import CSimulation
        try:
            with cache_warnings_to_stderr():
                if backend == "c":
                    return CSimulation(plan, c_code=c_code)
                return NumbaSimulation(plan, compile_numba(plan, source=numba_source))
        except (BackendUnavailable, CodeTooLarge) as exc:
            raise DiagramError(f"--backend {backend}: {exc}", Location("<command line>"),
                               hint="use --backend auto (the default: C where it can, else fused) or fused") from None
    if backend == "fused":
        from ..plan.sizecheck import CodeTooLarge
        from ..backends.fused import FusedSimulation
        try:
            return FusedSimulation(plan, code)
        except CodeTooLarge as exc:  # wide signals: the interpreter's numpy is the fast way
            print(f"note: {exc}: running the interpreter (--backend interpreted)", file=sys.stderr)
    from ..backends.simulation import Simulation
    return Simulation(plan)

@contextlib.contextmanager
def cache_warnings_to_stderr() -> Iterator[None]:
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

def run_plan(opts: RunOptions, d: Any, plan: Any, out: Path, requested: list[str],
             label: str = "", extra_info: dict | None = None, drive: Any = None,
             generated: Any = None) -> Outcome:
    """Run `plan` and write its signals (one instance) or instance folders (a batch) and run.json
    into `out` (a private folder, see outdir.py). A failed write stops the run and is returned
    in `Outcome.write_error`, its partial files removed. `drive(sim, rec, progress, stop)`, when
    given, does the stepping instead of ``sim.run`` (the replay of a live flight's stick trace, or
    a batch on Dask: then `plan` is a `BatchOutline`, compiled and run on the workers);
    `generated` is the plan's code when already at hand (the compile cache; see `simulation_for`)."""
    from ..output.progress import progress_for
    from ..output.parquet import ParquetStream
    from ..output.recording import Recording
    from ..output.writers import CsvStream
    from ..backends.csvtext import formatter as csv_formatter
    from ..base.units import header_units
    from .remotebatch import BatchOutline, RemoteSimulation
    remote = isinstance(plan, BatchOutline)
    sim = RemoteSimulation(plan, opts.backend) if remote else simulation_for(plan, opts.backend, generated, opts.quiet)
    header = Recording(plan).header()
    units = header_units(header, plan.record_units)
    static = dict(run_info(opts, d, plan, header, units), **(extra_info or {}))
    static["backend"] = getattr(sim, "backend", opts.backend)  # what runs (auto: c or fused; wide: interpreted)
    streamed = plan.n == 1 and opts.format in ("csv", "parquet")
    stream: Any = None
    status, message, code = "ok", "", EXIT_OK
    write_error: OutputError | None = None
    t0, cpu0 = time.perf_counter(), time.process_time()
    try:
        if streamed:
            target = out / f"signals.{opts.format}"
            stream = (CsvStream(target, header, csv_formatter()) if opts.format == "csv" else
                      ParquetStream(target, header, units, static))
    except OutputError as exc:
        write_error = exc
    rec = Recording(plan, stream, keep=opts.keep_traces)
    if d.metrics and not remote:  # (a remote batch's workers measure them)
        from ..format.metrics import MetricsAccumulator
        rec.metrics = MetricsAccumulator(d.metrics, plan)
    if write_error is None:
        bar = progress_for(sys.stderr, plan.dt, quiet=opts.quiet, start=sim.k, label=label)
        try:
            if drive is not None:
                drive(sim, rec, bar, lambda: bool(requested))
            else:
                sim.run(recording=rec, progress=bar, stop=lambda: bool(requested),
                        record_every=opts.record_every, on_fault=opts.on_fault)
        except SimulationFault as exc:
            status, message, code = "failed", exc.format(), EXIT_RUNTIME
        except OutputError as exc:
            write_error = exc
        finally:
            if bar is not None:
                bar.close()
    if requested and status == "ok" and write_error is None:
        status, message, code = "interrupted", f"interrupted by {requested[0]}", EXIT_INTERRUPTED
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    if remote:  # known now: the seeds each worker evaluated, and what the chunks ran on
        static.update(seeds=seeds(plan), backend=sim.backend)
    if rec.metrics is not None:
        try:
            rec.flush()
        except OutputError as exc:
            write_error = write_error or exc
        static["metrics"] = metric_info(rec, plan.n)
    info = dict(static, status=status, message=message, t_final=rec.last_time, steps=sim.k,
                faults=getattr(sim, "faults", 0),
                first_fault=getattr(sim, "first_fault", None) and sim.first_fault.format(),
                rows=len(rec), wall_time_s=round(wall, 6), cpu_time_s=round(cpu, 6))
    if write_error is None:
        try:
            write_results(rec, stream, plan, out, opts, units, info, status, header)
        except OutputError as exc:
            write_error = exc
    if write_error is not None:
        if stream is not None:
            stream.abort()
        info.update(status="failed", message=write_error.format())
        return Outcome("failed", write_error.format(), EXIT_RUNTIME, info, rec, sim, wall, write_error)
    return Outcome(status, message, code, info, rec, sim, wall)

def report(outcome: Outcome, folder: outdir.OutputFolder, opts: RunOptions, plan: Any, what: str) -> None:
    """What a run prints: its fault or interruption (and what was kept), or a one-line summary."""
    sim, rec, wall, out = outcome.sim, outcome.rec, outcome.wall, folder.out
    if getattr(sim, "faults", 0) and not opts.quiet:
        print(f"warning: {sim.faults} recorded steps had NaN or Inf values; the first: "
              f"{sim.first_fault.format().splitlines()[0]}", file=sys.stderr)
    if outcome.status != "ok":
        print(outcome.message, file=sys.stderr)
        last = rec.last_time if rec.last_time is not None else sim.t
        print(f"note: kept the {len(rec)} samples recorded up to t = {last:.9g} s in {out}/", file=sys.stderr)
        if folder.previous == "ok":
            print(f"note: this replaced the results of an earlier successful run in {out}/", file=sys.stderr)
    elif not opts.quiet:
        rate = sim.k / wall if wall > 0 else float("inf")
        print(f"{plan.name}: {sim.k} steps to t = {sim.t:g} s in {wall:.3f} s "
              f"({rate:,.0f} steps/s, {plan.t_end / wall if wall > 0 else float('inf'):,.1f}x real time, "
              f"backend {outcome.info.get('backend', opts.backend)}); " + what)
        metrics = outcome.info.get("metrics") or {}
        if metrics and plan.n == 1:
            print("metrics: " + ", ".join(f"{k} = {'nan' if v is None else f'{v:.6g}'}" for k, v in metrics.items()))

def failed_writing(folder: outdir.OutputFolder, error: OutputError, info: dict) -> int:
    """A write failed: remove every partial file; keep the earlier results in --out as they were
    or, where there were none, leave a run.json there that says the run failed."""
    folder.discard()
    message = error.format(folder.shown(error.path))
    print(message, file=sys.stderr)
    out = folder.out
    if folder.had_results:
        print(f"note: nothing of this run was kept; the earlier results in {out}/ are unchanged", file=sys.stderr)
        return EXIT_RUNTIME
    from ..output.writers import write_json
    try:
        folder.restart()
        write_json(dict(info, status="failed", message=message), folder.work / "run.json")
        folder.commit()
        print(f"note: the partial output was removed; {out}/run.json says the run failed", file=sys.stderr)
    except (OutputError, OSError):
        folder.discard()
        print(f"note: the partial output was removed; nothing could be written to {out}/", file=sys.stderr)
    return EXIT_RUNTIME

def commit_folder(folder: outdir.OutputFolder) -> int | None:
    """Put the finished folder in place; EXIT_RUNTIME (after saying why) if that fails."""
    try:
        folder.commit()
    except OutputError as exc:
        print(exc.format(), file=sys.stderr)
        return EXIT_RUNTIME
    return None

def prepare_folder(out: Path) -> outdir.OutputFolder:
    folder = outdir.prepare(out)
    for note in folder.notes:
        print(note, file=sys.stderr)
    return folder

def run_single(opts: RunOptions, d: Any, plan: Any, out: Path, *, drive: Any = None,
               extra_info: dict | None = None, what: str = "", generated: Any = None) -> int:
    """One run into `out` (`drive`, `extra_info` and `generated` as for `run_plan`; `what` is
    added to the summary line)."""
    folder = prepare_folder(out)
    try:
        # signals that come while the figures are drawn or the folder is put in place wait for it
        with stop_on_signals() as requested:
            outcome = run_plan(opts, d, plan, folder.work, requested, drive=drive, extra_info=extra_info,
                               generated=generated)
            if outcome.write_error is not None:
                return failed_writing(folder, outcome.write_error, outcome.info)
            figures, plot_error = None, None
            if opts.plot:
                try:
                    figures = plot_outcome(opts, d, plan, outcome, folder)
                except (DiagramError, OutputError) as exc:  # the run's results are kept all the same
                    plot_error = exc
            failed = commit_folder(folder)
    finally:
        folder.discard()
    report(outcome, folder, opts, plan, f"wrote {out}/signals.{opts.format} and run.json{what}")
    if plot_error is not None:
        raise shown(plot_error, folder)
    if figures is not None:
        figures()
    return failed if failed is not None else outcome.code

def shown(error: Exception, folder: outdir.OutputFolder) -> Exception:
    """`error` naming the final path of a file it names in the private folder."""
    if isinstance(error, OutputError):
        error.path = str(folder.shown(error.path))
    return error

def plot_outcome(opts: RunOptions, d: Any, plan: Any, outcome: Outcome, folder: outdir.OutputFolder,
                  where: Path | None = None, what: str = "") -> Any:
    """--plot: the diagram's figures of one run (what it recorded, also if it failed) into `where`
    (default the run's folder). Returns what to print once the folder is in place."""
    from ..output.plotting import from_recording, plot_run, read_signals
    rec = outcome.rec
    if not len(rec):
        return (lambda: None) if opts.quiet else (
            lambda: print("note: nothing was recorded, so there is nothing to plot", file=sys.stderr))
    where = where or folder.work
    signals = read_signals(where / f"signals.{opts.format}") if rec.stream is not None else from_recording(rec)
    signals.units = dict(outcome.info["units"])
    paths = [folder.shown(p) for p in plot_run(d.plots, signals, where, opts.plot_format, plan.name + what)]

    def report() -> None:
        if not opts.quiet:
            print(f"{plan.name}{what}: wrote {len(paths)} figure{'s' * (len(paths) != 1)}: "
                  + ", ".join(str(p) for p in paths))
    return report

def run_batch(opts: RunOptions, d: Any, plan: Any, out: Path, *, drive: Any = None) -> int:
    """A batch plan's run into `out`: instances/NNN/ (with traces), summary.csv and run.json.
    `drive`, when given, runs it instead of this process (``--executor dask``: app/distributed.py)."""
    folder = prepare_folder(out)
    try:
        with stop_on_signals() as requested:
            outcome = run_plan(opts, d, plan, folder.work, requested, label=f"{plan.n} instances (batch) ",
                               extra_info={"mode": "batch" if drive is None else "batch on dask"},
                               drive=drive)
            if outcome.write_error is not None:
                return failed_writing(folder, outcome.write_error, outcome.info)
            failed = commit_folder(folder)
    finally:
        folder.discard()
    kept = [f"{out}/{name}/" for name in ("instances", "traces") if (outcome.info.get("outputs") or {}).get(name)]
    wrote = f"wrote {plan.n} instances to {' and '.join(kept)}, " if opts.keep_traces else \
        f"ran {plan.n} instances (no traces without --keep-traces); wrote "
    report(outcome, folder, opts, plan, wrote + f"{out}/summary.csv and run.json")
    _plot_note(opts, out)
    return failed if failed is not None else outcome.code

def _plot_note(opts: RunOptions, out: Path) -> None:
    if opts.plot:
        print(f"note: --plot draws single runs and sweeps run one by one (up to {ONE_BY_ONE_MAX} "
              f"instances); plot an instance of this batch with 'blockrun plot {out}/instances/000'",
              file=sys.stderr)
