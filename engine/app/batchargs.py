"""The batch a run is asked for on the command line: a --sweep grid, a --sweep-file, or
--monte-carlo N random draws of the --vary params (over the grid, if one is given).

Each instance is a dict of overrides (NAME -> value text, as for --set); a bad option is a
located error at ``<command line>`` with a hint.
"""
from __future__ import annotations

import argparse
import math
from typing import Any

from ..base import limits
from ..base.errors import DiagramError, Location
from .cmdline import split_values


def monte_carlo_instances(args: argparse.Namespace, d: Any, sets: dict, options: dict,
                          grid: list[dict[str, str]] | None) -> tuple[list[dict[str, str]] | None, dict | None]:
    """The batch of --monte-carlo N draws of the --vary params over the --sweep grid (or the grid
    itself without --monte-carlo), and what run.json says about the draws (None without)."""
    n = getattr(args, "monte_carlo", 0) or 0
    if not n:
        if getattr(args, "vary", None):
            raise DiagramError("--vary needs --monte-carlo N (the number of draws)", Location("<command line>"),
                               hint="for example --monte-carlo 100 --vary m=normal(5, 0.25)")
        return grid, None
    if n < 1:
        raise DiagramError(f"--monte-carlo {n}: expected a number of draws >= 1", Location("<command line>"))
    if not 0 <= args.seed < 2 ** 63:
        raise DiagramError(f"--seed must be a whole number >= 0 (below 2**63), got {args.seed}",
                           Location("<command line>"), hint="for example --seed 7")
    from . import montecarlo
    from ..plan.compiler import compile
    varies = montecarlo.parse_vary(args.vary)
    limits.check_instances(n * (len(grid) if grid else 1), Location("<command line>"), "--monte-carlo")
    seeded = montecarlo.seeded_blocks(compile(d, params=sets, **options))
    if not varies and not seeded:
        raise DiagramError("--monte-carlo: nothing to vary", Location("<command line>"),
                           hint="give --vary NAME=DIST, or use blocks with a seed (noisy sensors)")
    info = {"draws": n, "seed": args.seed, "vary": {v.name: v.text for v in varies}, "seeded_blocks": seeded}
    return montecarlo.instances(grid, n, varies, args.seed, seeded), info


def sweep_instances(args: argparse.Namespace) -> list[dict[str, str]] | None:
    """The batch of a --sweep grid or a --sweep-file, or None for a single run."""
    sweeps = getattr(args, "sweep", []) or []
    file = getattr(args, "sweep_file", None)
    if sweeps and file:
        raise DiagramError("give --sweep or --sweep-file, not both", Location("<command line>"))
    if file:
        from ..format.sweepfile import read_sweep_file
        return read_sweep_file(file)
    if not sweeps:
        return None
    import itertools
    axes = []
    for item in sweeps:
        name, eq, values = item.partition("=")
        vals = [v for v in split_values(values)] if eq else []
        if not name.strip() or not vals or any(not v for v in vals):
            raise DiagramError(f"--sweep {item!r}: expected NAME=V1,V2,...", Location("<command line>"),
                               hint="for example --sweep k1_z=1,2,4,8")
        axes.append([(name.strip(), v) for v in vals])
    limits.check_instances(math.prod(len(a) for a in axes), Location("<command line>"), "--sweep")
    return [dict(combo) for combo in itertools.product(*axes)]


def check_executor_options(args: argparse.Namespace, instances: list[dict] | None) -> None:
    """--executor dask and its options: numbers in range, and options that need it given with it."""
    where = Location("<command line>")
    for name in ("workers", "chunk"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise DiagramError(f"--{name} {value}: expected a whole number >= 1", where,
                               hint=f"for example --executor dask --{name} 4")
    if args.executor != "dask":
        given = [f"--{name}" for name in ("scheduler", "workers", "chunk") if getattr(args, name) is not None]
        if given:
            raise DiagramError(f"{given[0]} needs --executor dask", where,
                               hint=f"for example --executor dask {given[0]} ...")
        return
    if instances is None:
        raise DiagramError("--executor dask runs batches: give --sweep, --sweep-file or --monte-carlo", where,
                           hint="a single run is one task; run it without --executor")
    if args.scheduler is not None and args.workers is not None:
        raise DiagramError("--workers sizes the LocalCluster started without --scheduler; an existing "
                           "scheduler has its own workers", where, hint="give one of --scheduler and --workers")
    if args.sticks:
        raise DiagramError("--sticks replays one flight; it does not run on --executor dask", where)


def dask_drive_for(args: argparse.Namespace, opts: Any, d: Any, sets: dict, options: dict,
                   instances: list[dict]) -> Any:
    """The runner's `drive` that runs the batch on Dask (None with --executor local)."""
    if args.executor != "dask":
        return None
    from .distributed import DaskDrive, DaskSettings
    from .sweeprun import runs_one_by_one
    settings = DaskSettings(scheduler=args.scheduler, workers=args.workers, chunk=args.chunk)
    return DaskDrive(settings, d, sets, options, instances, backend=opts.backend,
                     record_every=opts.record_every, on_fault=opts.on_fault, keep=opts.keep_traces,
                     scalar=runs_one_by_one(len(instances), opts.keep_traces))
