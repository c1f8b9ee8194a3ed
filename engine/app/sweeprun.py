"""A sweep run one by one: each instance its own scalar run into ``instances/NNN/`` (with its
own progress line, files, status and figures; a failing instance does not stop the others),
then the sweep's summary.csv and run.json.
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
from .runwrite import final_row, metric_rows, write_summary


def run_one_by_one(opts: RunOptions, d: Any, plans: list[Any], instances: list[dict], out: Path) -> int:
    """Each sweep instance as its own scalar run into instances/NNN/, then summary.csv and run.json."""
    from ..output.recording import Recording
    from ..output.writers import write_json
    folder = prepare_folder(out)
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
                write_summary(folder.work / "summary.csv", instances, statuses, finals, header, measured)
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
              f"{out}/summary.csv and run.json")
    if status != "ok" and folder.previous == "ok":
        print(f"note: this replaced the results of an earlier successful run in {out}/", file=sys.stderr)
    if plot_error is not None:
        raise shown(plot_error, folder)
    if commit_failed is not None:
        return commit_failed
    return EXIT_INTERRUPTED if status == "interrupted" else (EXIT_RUNTIME if failed else EXIT_OK)

def _describe(overrides: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in overrides.items())
