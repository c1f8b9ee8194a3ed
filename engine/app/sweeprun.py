"""A sweep run one by one: each instance its own scalar run into ``instances/NNN/`` (with its
own progress line, files, status and figures; a failing instance does not stop the others),
with ``--keep-traces`` also its part of the traces/ Parquet dataset, then the sweep's
summary.csv (and summary.parquet) and run.json.

Which batches run so (`runs_one_by_one`) is decided by the batch alone, never by where it
runs: on Dask (engine/app/distributed.py) the same batches run each instance on the same
scalar code, so an executor never changes a number.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from ..base.errors import DiagramError, OutputError
from .runinfo import static_info, sweep_info
from .runner import (EXIT_INTERRUPTED, EXIT_OK, EXIT_RUNTIME, commit_folder, failed_writing, plot_outcome,
                     prepare_folder, run_plan, shown, stop_on_signals)
from .runoptions import RunOptions
from .runwrite import final_row, instance_meta, metric_rows, outputs_info, write_summary


def runs_one_by_one(n: int, keep_traces: bool) -> bool:
    """Whether a batch of `n` instances runs instance by instance, each on scalar code: up to
    `runner.ONE_BY_ONE_MAX` instances whose traces are kept (a Monte Carlo run without traces
    is one batch: its point is the metrics of many draws)."""
    from . import runner
    return keep_traces and n <= runner.ONE_BY_ONE_MAX


def _write_trace_part(opts: RunOptions, plan: Any, outcome: Any, where: Path, dataset: Path, i: int,
                      overrides: dict) -> None:
    """Instance i's part of the traces/ dataset, from what its run recorded (its signals file)."""
    from ..output.traceset import signals_table, write_part
    if outcome.rec.stream is None:
        header, table = outcome.rec.header(), outcome.rec.table(0)
    else:
        header, table = signals_table(where / f"signals.{opts.format}")
    meta = dict(instance_meta(opts, plan, outcome.info, outcome.info["units"], 0, part=True), instance=i,
                overrides=dict(overrides))
    write_part(dataset, i, header, table, outcome.info["units"], meta)


def run_one_by_one(opts: RunOptions, d: Any, plans: list[Any], instances: list[dict], out: Path) -> int:
    """Each sweep instance as its own scalar run into instances/NNN/, then summary.csv and run.json."""
    from ..output.parquet import pyarrow_missing
    from ..output.recording import Recording
    from ..output.traceset import TRACES
    from ..output.writers import write_json
    folder = prepare_folder(out)
    dataset = opts.trace_dataset and pyarrow_missing() is None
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
                outcome = run_plan(opts, d, plan, where, requested, label=f"instance {i + 1}/{n} ",
                                   extra_info={"instance": i, "sweep": dict(instances[i])})
                if outcome.write_error is not None:  # a full disk fails every later instance too
                    statuses[i] = "failed"
                    return failed_writing(folder, outcome.write_error, sweep_info(outcome.info, instances, plans,
                                                                                    statuses, "", 0.0))
                if dataset:
                    try:
                        _write_trace_part(opts, plan, outcome, where, folder.work / TRACES, i, instances[i])
                    except OutputError as exc:
                        statuses[i] = "failed"
                        return failed_writing(folder, exc, sweep_info(outcome.info, instances, plans, statuses,
                                                                      "", 0.0))
                outcomes.append(outcome)
                statuses[i], finals[i] = outcome.status, final_row(outcome.rec)
                measured[i] = metric_rows(outcome.info, 1)[0]
                if opts.plot and plot_error is None:
                    try:
                        figures.append(plot_outcome(opts, d, plan, outcome, folder, where,
                                                     f" ({_describe(instances[i])})"))
                    except (DiagramError, OutputError) as exc:  # the runs go on; the error comes at the end
                        plot_error = exc
                if outcome.status == "failed":
                    print(f"instance {i} ({_describe(instances[i])}): {outcome.message}", file=sys.stderr)
                elif outcome.status == "ok" and not opts.quiet and sys.stderr.isatty():
                    print(f"instance {i + 1}/{n} ({_describe(instances[i])}): ok, t = {outcome.sim.t:g} s in "
                          f"{outcome.wall:.2f} s", file=sys.stderr)
            header = Recording(plans[0]).header()
            wall = time.perf_counter() - t0
            failed = [i for i, s in enumerate(statuses) if s == "failed"]
            interrupted = "interrupted" in statuses or "not run" in statuses
            status = "interrupted" if interrupted else ("failed" if failed else "ok")
            message = (f"interrupted by {requested[0]}" if requested else
                       f"instances {', '.join(map(str, failed))} failed" if failed else "")
            first = outcomes[0].info if outcomes else static_info(opts, d, plans[0])
            info = sweep_info(first, instances, plans, statuses, message, wall, status)
            try:
                missing = write_summary(folder.work / "summary.csv", instances, statuses, finals, header, measured)
                info["outputs"] = outputs_info(opts, missing, True, dataset)
                write_json(info, folder.work / "run.json")
            except OutputError as exc:
                return failed_writing(folder, exc, dict(info, statuses=statuses))
            commit_failed = commit_folder(folder)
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
    elif not opts.quiet:
        steps = sum(o.sim.k for o in outcomes)
        print(f"{plans[0].name}: {n} instances one by one, {steps} steps in {wall:.3f} s; wrote {out}/instances/, "
              + (f"{out}/traces/, " if dataset else "") + f"{out}/summary.csv and run.json")
    if status != "ok" and folder.previous == "ok":
        print(f"note: this replaced the results of an earlier successful run in {out}/", file=sys.stderr)
    if plot_error is not None:
        raise shown(plot_error, folder)
    if commit_failed is not None:
        return commit_failed
    return EXIT_INTERRUPTED if status == "interrupted" else (EXIT_RUNTIME if failed else EXIT_OK)

def _describe(overrides: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in overrides.items())
