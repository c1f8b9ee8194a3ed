"""``blockrun plot OUTDIR``: the figures of a previous run, a sweep or a Monte Carlo run.

A single run's folder gets the diagram's panels (its ``plots:`` section, from --diagram or
the run's own diagram); a sweep's folder gets every instance in the same panels (or, with
--each, each instance's figures in its own folder); a Monte Carlo folder without traces
gets its metrics.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

from ..base.errors import DiagramError, Location, printable
from .runner import EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    from ..output.plotting import require_matplotlib
    require_matplotlib()
    if args.out:
        check_folder_path(Path(args.out), f"--out {args.out}", "the figures")
    folder = Path(args.outdir)
    instances = folder / "instances"
    signals = any((folder / f"signals.{f}").exists() for f in ("csv", "npz", "parquet"))
    if not signals and not instances.is_dir() and (folder / "summary.csv").is_file():
        if args.each and (folder / "traces").is_dir():
            return _plot_each_part(args, folder)
        return _plot_ensemble(args, folder)  # the traces/ dataset, or a Monte Carlo run's metrics alone
    if instances.is_dir() and not signals:
        if not args.each:  # a sweep's folder: every instance in the same panels
            return _plot_ensemble(args, folder)
        # --each: the figures of every instance, each into its own folder
        for inst in _sweep_instances_of(folder):
            sub = argparse.Namespace(**vars(args))
            sub.outdir, sub.out = str(inst), str(Path(args.out) / inst.name) if args.out else None
            try:
                _plot_folder(sub)
            except DiagramError as exc:
                if "recorded no samples" not in exc.message:
                    raise
                print(f"note: {inst} recorded no samples; no figures", file=sys.stderr)
        return EXIT_OK
    return _plot_folder(args)


def check_folder_path(folder: Path, option: str, what: str) -> None:
    """Refuse a folder that is, or would be inside, an existing file: a usage error found before
    any drawing (a failure to write later is an OutputError, exit 1)."""
    for p in (folder, *folder.parents):
        if p.exists():
            if not p.is_dir():
                raise DiagramError(f"{option}: cannot write {what} there: {p} is a file",
                                   Location("<command line>"), hint="give a folder path (created if needed)")
            return


def _sweep_instances_of(folder: Path) -> list[Path]:
    """The instance folders of a sweep's output folder: those its run.json counts ('batch'), when
    it does (an older blockrun could leave a larger earlier sweep's extra folders behind)."""
    found = sorted(p for p in (folder / "instances").iterdir() if p.is_dir())
    try:
        n = json.loads((folder / "run.json").read_text(encoding="utf-8")).get("batch")
    except (OSError, ValueError, AttributeError):
        return found
    if not isinstance(n, int) or isinstance(n, bool):
        return found
    names = {f"{i:03d}" for i in range(n)}
    for p in found:
        if p.name not in names:
            print(f"note: {p} is not part of the run in {folder} ({n} instances, see its run.json); "
                  "not drawn", file=sys.stderr)
    return [p for p in found if p.name in names]


def _plot_ensemble(args: argparse.Namespace, folder: Path) -> int:
    """`blockrun plot` of a sweep or Monte Carlo folder: all instances in the diagram's panels,
    from instances/NNN/ or the traces/ dataset (or the metrics alone without traces)."""
    from ..output.ensemble import plot_ensemble, read_trace_members
    from ..output.plotting import read_run
    info = _sweep_info(folder)
    if (folder / "instances").is_dir():
        found = _sweep_instances_of(folder)
        members = [(i, read_run(p)[1]) for i, p in enumerate(found)]   # 000, 001, ...: i is the instance
        if found:
            info = read_run(found[0])[0]
    else:
        members = read_trace_members(folder, _batch_of(info), _units_of(info))
    plots, notes = _plots_of_run(args, info)
    name = str(info.get("name", "")) or folder.name
    paths = plot_ensemble(folder, members, plots, Path(args.out) if args.out else folder, args.format, name,
                          args.color_by)
    if not args.quiet:
        for note in notes:
            print(printable(note), file=sys.stderr)
        what = f"{len(members)} instances" if members else "the metrics (no traces were kept)"
        print(printable(f"{name}: wrote {len(paths)} figure{'s' * (len(paths) != 1)} of {what}: "
                        + ", ".join(str(p) for p in paths)))
    return EXIT_OK


def _plot_each_part(args: argparse.Namespace, folder: Path) -> int:
    """``--each`` on a folder whose traces are the traces/ dataset: each instance's figures into
    NNN/ of --out (there is no instance folder to draw into, and the run's folder holds only
    what the run wrote)."""
    from ..output.ensemble import read_trace_members
    from ..output.plotting import plot_run
    if not args.out:
        raise DiagramError(f"--each: {folder} keeps its traces in the traces/ Parquet dataset, without "
                           "instance folders to draw each instance's figures into", Location("<command line>"),
                           hint=f"give --out DIR (each instance's figures go into DIR/NNN/), e.g. "
                                f"blockrun plot {folder} --each --out {folder.name}-figures")
    info = _sweep_info(folder)
    plots, notes = _plots_of_run(args, info)
    name = str(info.get("name", "")) or folder.name
    out = Path(args.out)
    overrides = info.get("instances") if isinstance(info.get("instances"), list) else []
    for i, signals in read_trace_members(folder, _batch_of(info), _units_of(info)):
        if not len(signals.time):
            print(f"note: instance {i} recorded no samples; no figures", file=sys.stderr)
            continue
        given = overrides[i] if i < len(overrides) and isinstance(overrides[i], dict) else {}
        title = f"{name} ({', '.join(f'{k}={v}' for k, v in given.items())})"
        paths = plot_run(plots, signals, out / f"{i:03d}", args.format, title)
        if not args.quiet:
            print(printable(f"{title}: wrote {len(paths)} figure{'s' * (len(paths) != 1)}: "
                            + ", ".join(str(p) for p in paths)))
    if not args.quiet:
        for note in notes:
            print(printable(note), file=sys.stderr)
    return EXIT_OK


def _sweep_info(folder: Path) -> dict:
    try:
        info = json.loads((folder / "run.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return info if isinstance(info, dict) else {}


def _batch_of(info: dict) -> int | None:
    n = info.get("batch")
    return n if isinstance(n, int) and not isinstance(n, bool) else None


def _units_of(info: dict) -> dict[str, str]:
    units = info.get("units")
    return {str(k): str(v) for k, v in units.items()} if isinstance(units, dict) else {}


def _plots_of_run(args: argparse.Namespace, info: dict) -> tuple[Any, list[str]]:
    """The `plots:` section for a run (from --diagram, or the run's diagram) and notes about it."""
    from ..format.diagram import load
    from ..output.plotting import diagram_candidates
    if args.diagram:
        return load(args.diagram).plots, []
    found = next((p for p in diagram_candidates(info) if p.is_file()), None)
    if found is None:
        return None, [f"note: the run's diagram ({info.get('diagram', 'not named in run.json')}) was not "
                      "found; plotting every recorded signal (--diagram FILE gives its plots)"]
    d = load(found)
    notes = []
    if info.get("sha256") and hashlib.sha256(d.source_text.encode()).hexdigest() != info["sha256"]:
        notes.append(f"note: {found} changed since the run; its current 'plots:' section is used")
    return d.plots, notes


def _plot_folder(args: argparse.Namespace) -> int:
    from ..output.plotting import plot_run, read_run
    folder = Path(args.outdir)
    info, signals = read_run(folder)
    name = str(info.get("name", "")) or folder.name
    plots, notes = _plots_of_run(args, info)
    if not len(signals.time):
        raise DiagramError(f"{folder}: the run recorded no samples, so there is nothing to plot",
                           Location("<command line>"), hint="check the diagram's 'record' section")
    reference = None
    if args.compare:
        _, reference = read_run(args.compare)
        reference.label = str(args.compare)
    if info.get("sweep") or info.get("instance") is not None:
        name += f" ({', '.join(f'{k}={v}' for k, v in (info.get('sweep') or info.get('overrides') or {}).items())})"
    paths = plot_run(plots, signals, Path(args.out) if args.out else folder, args.format, name, reference)
    if not args.quiet:
        for note in notes:  # run.json is data from disk: what it says is printed escaped
            print(printable(note), file=sys.stderr)
        print(printable(f"{name}: wrote {len(paths)} figure{'s' * (len(paths) != 1)}: "
                        + ", ".join(str(p) for p in paths)))
    return EXIT_OK
