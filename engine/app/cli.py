"""The ``blockrun`` command line.

    blockrun DIAGRAM.yaml [options]     same as 'blockrun run'
    blockrun run DIAGRAM.yaml [--t-end T] [--dt DT] [--solver S] [--set NAME=VALUE]...
                 [--out DIR] [--format csv|npz|parquet] [--plot] [--plot-format png|svg|pdf] [--quiet]
                 [--sweep NAME=V1,V2,...]... [--sweep-file FILE.csv] [--record-every K] [--force]
                 [--limit NAME=VALUE]...
    blockrun validate DIAGRAM.yaml [--set NAME=VALUE]...
    blockrun blocks [TYPE]
    blockrun schema
    blockrun compile DIAGRAM.yaml --emit python    the generated fused step code
    blockrun plot OUTDIR [--format png|svg|pdf] [--out DIR] [--diagram FILE] [--compare OTHER]   figures of a run
    blockrun graph DIAGRAM.yaml -o FILE [--format svg|png|dot|mermaid] [--expand]   its picture
    blockrun fly DIAGRAM.yaml [--port N] [--host H] [--speed S] [--open] [--out DIR] [--set ...]
                 [--backend fused|numba] [--t-end T]      fly it live from a browser page
    blockrun DIAGRAM.yaml --sticks OUT/sticks.csv         replay a live flight, bit for bit
    blockrun view OUTDIR [--html FILE] [--port N] [--host H] [--open]   play a recorded run in the 3D page
    blockrun edit DIAGRAM.yaml [--port N] [--host H] [--open]   edit it as a block diagram in a browser page
    blockrun edit DIAGRAM.yaml --apply EDITS.json [--allow-invalid]   scripted edits, saved into the file
    blockrun export fmu DIAGRAM.yaml -o NAME.fmu [--fmi 2.0] [--set ...]   an FMI co-simulation FMU (C)

Exit codes: 0 ok, 1 runtime failure, 2 invalid diagram or usage, 130 interrupted (SIGINT/SIGTERM).
"""
from __future__ import annotations

import argparse
import errno
import hashlib
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Sequence

from ..base import limits
from ..base.errors import DiagramError, Location, OutputError, printable
from ..base.names import path_inside
from .cmdline import number, parse_sets, split_values
from .runner import EXIT_OK, EXIT_RUNTIME, EXIT_USAGE, version
from ..model.solvers import SOLVER_NAMES

COMMANDS = ("run", "validate", "blocks", "schema", "compile", "plot", "graph", "fly", "view", "edit", "export")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one '<command line>: error: ...' line and a hint, like every
    other error (argparse would print the whole usage text first)."""

    def error(self, message: str) -> Any:
        print(f"<command line>: error: {message}\n  hint: see '{self.prog} --help'", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="blockrun", description="Fixed-step block-diagram simulation from YAML.",
                                 epilog="'blockrun DIAGRAM.yaml' is short for 'blockrun run DIAGRAM.yaml'.")
    ap.add_argument("--version", action="version", version=f"blockrun {version('blockrun')}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    def limit_option(p: argparse.ArgumentParser) -> None:
        p.add_argument("--limit", dest="limits", action="append", default=[], metavar="NAME=VALUE",
                       help="raise a resource limit, e.g. --limit blocks=20000 (repeatable; "
                            "the limits are listed in docs/limits.md)")

    def overrides(p: argparse.ArgumentParser) -> None:
        limit_option(p)
        p.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE",
                       help="override a param ('k1_z=8') or a block parameter ('kx.gain=-4'); repeatable; "
                            "VALUE may be an expression")
        p.add_argument("--t-end", dest="t_end", metavar="T", help="end time in seconds")
        p.add_argument("--dt", metavar="DT", help="base step in seconds")
        p.add_argument("--solver", choices=SOLVER_NAMES, help="fixed-step solver")

    run = sub.add_parser("run", help="run a diagram and write its recorded signals")
    run.add_argument("diagram", help="diagram file (.yaml)")
    overrides(run)
    run.add_argument("--out", metavar="DIR", help="output folder (default out/<diagram name>/)")
    run.add_argument("--format", choices=("csv", "npz", "parquet"), default="csv",
                     help="signals file format (parquet needs pyarrow: pip install 'blockrun[parquet]'); "
                          "csv and parquet carry the units, parquet also the run's metadata")
    run.add_argument("--force", action="store_true",
                     help="write the recorded output even if it would exceed the 'output_bytes' limit")
    run.add_argument("--plot", action="store_true",
                     help="after the run, draw the diagram's plots (or every recorded signal) into the "
                          "output folder (needs matplotlib: pip install 'blockrun[plot]')")
    run.add_argument("--plot-format", dest="plot_format", choices=("png", "svg", "pdf"), default="png",
                     help="figure file format for --plot (default png)")
    run.add_argument("--quiet", "-q", action="store_true",
                     help="print nothing but errors (no summary, no progress bar) and the warning that "
                          "a cache folder is not used")
    run.add_argument("--backend", choices=("fused", "interpreted", "numba", "c"), default="fused",
                     help="fused: generated straight-line code (default); interpreted: the reference "
                          "interpreter, block by block; numba: the fused code compiled to machine code "
                          "(pip install 'blockrun[fast]'; cached on disk in a private folder: docs/semantics.md); "
                          "c: the fused code as C, built by the system compiler (cc) and cached likewise (docs/fmi.md)")
    run.add_argument("--on-fault", dest="on_fault", choices=("stop", "warn"), default="stop",
                     help="stop (default): a NaN/Inf stops the run with exit 1; warn: keep going, "
                          "count the faulty steps in run.json (on every backend: the faulty steps are done "
                          "by the reference interpreter)")
    run.add_argument("--record-every", dest="record_every", type=int, default=1, metavar="K",
                     help="record every K-th step (and the last one); default 1")
    run.add_argument("--sweep", action="append", default=[], metavar="NAME=V1,V2,...",
                     help="run a batch: one instance per value (repeat for a grid of every "
                          "combination); NAME as for --set, values may be expressions")
    run.add_argument("--sweep-file", dest="sweep_file", metavar="FILE.csv",
                     help="run a batch: a CSV file whose header names params and whose rows are instances")

    run.add_argument("--monte-carlo", dest="monte_carlo", type=int, default=0, metavar="N",
                     help="run a batch of N random draws of the --vary params (times the --sweep grid); "
                          "blocks with a seed (sensor noise) get a seed per draw")
    run.add_argument("--vary", action="append", default=[], metavar="NAME=DIST",
                     help="with --monte-carlo: normal(mu, sigma), uniform(low, high) or values V1,V2,... "
                          "(one picked at random); NAME as for --set")
    run.add_argument("--keep-traces", dest="keep_traces", action="store_true",
                     help="with --monte-carlo: also write every draw's signals (instances/NNN/); without it "
                          "only summary.csv (values, metrics, final values) and run.json are written")
    run.add_argument("--seed", type=int, default=0, metavar="S",
                     help="with --monte-carlo: the base seed of every draw (default 0; recorded in run.json)")
    run.add_argument("--sticks", metavar="OUT/sticks.csv",
                     help="replay a live flight: apply its stick trace at the same steps (joysticks switched "
                          "to host input as in 'blockrun fly'; the flight's params from the run.json beside it); "
                          "reproduces its signals bit for bit, to its final step unless --t-end is given")

    fly = sub.add_parser("fly", help="fly a diagram live from a browser page (pip install 'blockrun[live]')")
    fly.add_argument("diagram", help="diagram file (.yaml)")
    overrides(fly)
    fly.add_argument("--port", type=int, default=8765, metavar="N", help="TCP port (default 8765; 0 picks a free one)")
    fly.add_argument("--host", default="127.0.0.1", metavar="HOST",
                     help="address to listen on (default 127.0.0.1; any other address needs the printed token)")
    fly.add_argument("--speed", default="1", metavar="S", help="simulated seconds per wall second, 0.1 to 10 (default 1)")
    fly.add_argument("--open", action="store_true", help="open the page in the default browser")
    fly.add_argument("--out", metavar="DIR", help="where the flights are recorded (default out/<diagram name>-live/)")
    fly.add_argument("--format", choices=("csv", "parquet"), default="csv", help="signals file format")
    fly.add_argument("--backend", choices=("fused", "numba", "interpreted"), default="fused",
                     help="fused (default), numba (pip install 'blockrun[fast]') or interpreted")
    fly.add_argument("--failsafe", default="0.5", metavar="S",
                     help="seconds without a message from the controlling page before every input returns "
                          "to neutral (default 0.5)")
    fly.add_argument("--verbose", "-v", action="store_true", help="log the runtime's events to stderr")

    view = sub.add_parser("view", help="play a recorded run (batch or live) in the 3D page, or write it as one "
                                       "self-contained HTML file")
    view.add_argument("outdir", metavar="OUTDIR", help="a run's output folder (signals.csv or .parquet and run.json)")
    view.add_argument("--html", metavar="FILE", help="write one HTML file that plays with no server and no network")
    view.add_argument("--port", type=int, default=8766, metavar="N", help="TCP port (default 8766; 0 picks a free one)")
    view.add_argument("--host", default="127.0.0.1", metavar="HOST",
                      help="address to listen on (default 127.0.0.1; any other address needs the printed token)")
    view.add_argument("--open", action="store_true", help="open the page (or the HTML file) in the default browser")

    val = sub.add_parser("validate", help="check diagrams without running them")
    val.add_argument("diagrams", nargs="+", metavar="diagram",
                     help="diagram files (.yaml); each is reported, exit 2 if any is invalid")
    overrides(val)

    blk = sub.add_parser("blocks", help="list the block types, or describe one")
    blk.add_argument("type", nargs="?", help="a block type, e.g. Gain")

    sub.add_parser("schema", help="print the JSON Schema of the diagram format")

    comp = sub.add_parser("compile", help="show the fused step code generated for a diagram")
    comp.add_argument("diagram")
    overrides(comp)
    comp.add_argument("--emit", choices=("python",), default="python", help="what to print")
    comp.add_argument("--batch", type=int, default=1, metavar="N",
                      help="generate the batch (numpy) code for N instances")

    plot = sub.add_parser("plot", help="draw the figures of a previous run from its output folder")
    plot.add_argument("outdir", metavar="OUTDIR", help="a run's output folder (signals.csv and run.json)")
    plot.add_argument("--format", choices=("png", "svg", "pdf"), default="png", help="figure file format")
    plot.add_argument("--out", metavar="DIR", help="where to write the figures (default OUTDIR)")
    plot.add_argument("--compare", metavar="OTHER_OUTDIR",
                      help="draw another run of the same diagram dotted in the same panels "
                           "(e.g. the run before you changed a gain)")
    plot.add_argument("--diagram", metavar="FILE",
                      help="take the 'plots:' section from this diagram (default: the run's, from run.json)")
    plot.add_argument("--each", action="store_true",
                      help="a sweep's folder: draw each instance's figures into its own folder instead of "
                           "all instances in the same panels")
    plot.add_argument("--color-by", dest="color_by", metavar="NAME",
                      help="a sweep's folder: colour the instances by this summary.csv column "
                           "(default: the first swept param)")
    plot.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    limit_option(plot)

    graph = sub.add_parser("graph", help="draw the block diagram (Graphviz SVG/PNG, DOT or Mermaid)")
    graph.add_argument("diagram")
    graph.add_argument("-o", "--output", required=True, metavar="FILE",
                       help="picture file; '-' writes DOT or Mermaid text to stdout")
    graph.add_argument("--format", choices=("svg", "png", "dot", "mermaid"),
                       help="picture format (default: from FILE's suffix, else svg)")
    graph.add_argument("--expand", action="store_true",
                       help="draw the blocks inside subsystems (default: a subsystem is one box)")
    graph.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    limit_option(graph)

    from .export import add_parser as add_export
    add_export(sub, overrides)

    edit = sub.add_parser("edit", help="edit a diagram file in place: in a browser page, or apply a JSON list "
                                       "of operations (docs/editor.md), validate, save")
    edit.add_argument("diagram", help="diagram file (.yaml)")
    edit.add_argument("--port", type=int, default=8767, metavar="N",
                      help="the page's TCP port (default 8767; 0 picks a free one)")
    edit.add_argument("--host", default="127.0.0.1", metavar="HOST",
                      help="address to listen on (default 127.0.0.1; any other address needs the printed token)")
    edit.add_argument("--open", action="store_true", help="open the page in the default browser")
    edit.add_argument("--apply", metavar="EDITS.json", help="the operations to apply (a JSON list)")
    edit.add_argument("--allow-invalid", dest="allow_invalid", action="store_true",
                      help="save the result even if it does not validate (exit 2 all the same)")
    limit_option(edit)
    return ap


def _monte_carlo(args: argparse.Namespace, d: Any, sets: dict, options: dict,
                 grid: list[dict[str, str]] | None) -> list[dict[str, str]] | None:
    """The batch of --monte-carlo N draws of the --vary params over the --sweep grid (or the grid)."""
    n = getattr(args, "monte_carlo", 0) or 0
    if not n:
        if getattr(args, "vary", None):
            raise DiagramError("--vary needs --monte-carlo N (the number of draws)", Location("<command line>"),
                               hint="for example --monte-carlo 100 --vary m=normal(5, 0.25)")
        return grid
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
    args.monte_carlo_info = {"draws": n, "seed": args.seed, "vary": {v.name: v.text for v in varies},
                             "seeded_blocks": seeded}
    return montecarlo.instances(grid, n, varies, args.seed, seeded)


def _sweep_instances(args: argparse.Namespace) -> list[dict[str, str]] | None:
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


def _compile(args: argparse.Namespace, path: str | None = None) -> tuple[Any, Any]:
    from ..plan.compiler import compile
    from ..format.diagram import load
    d = load(args.diagram if path is None else path)
    plan = compile(d, params=parse_sets(args.sets), t_end=number(args.t_end, "--t-end"),
                   dt=number(args.dt, "--dt"), solver=args.solver, batch=_sweep_instances(args))
    return d, plan


def _print_warnings(d: Any, args: argparse.Namespace) -> None:
    """The diagram's load warnings on stderr, as ``file:line:col: warning: ...`` (not with --quiet)."""
    if not getattr(args, "quiet", False):
        for w in d.warnings:
            print(w.format(), file=sys.stderr)


def cmd_export(args: argparse.Namespace) -> int:
    from .export import cmd_export as export
    return export(args)


def cmd_validate(args: argparse.Namespace) -> int:
    """Each file is checked and reported on its own (an error does not stop the others)."""
    failed = 0
    for path in args.diagrams:
        try:
            d, plan = _compile(args, path)
        except DiagramError as exc:
            print(exc.format(), file=sys.stderr)
            failed += 1
            continue
        _print_warnings(d, args)
        print(f"{path}: ok ({len(plan.nodes)} blocks, {plan.nx} continuous states, "
              f"{plan.n_steps} steps of {plan.dt:g} s, {plan.solver.name})")
    if failed and len(args.diagrams) > 1:
        print(f"{failed} of {len(args.diagrams)} diagrams are invalid", file=sys.stderr)
    return EXIT_USAGE if failed else EXIT_OK


def cmd_run(args: argparse.Namespace) -> int:
    from . import runner
    from ..plan.compiler import compile
    from ..format.diagram import load
    if args.plot:  # before the run, not after minutes of it
        from ..output.plotting import require_matplotlib
        require_matplotlib()
    if args.record_every < 1:
        raise DiagramError("--record-every must be at least 1", Location("<command line>"))
    from ..output.recording import check_format_available
    check_format_available(args.format, "--format csv (the default) or npz")
    d = load(args.diagram)
    sets = parse_sets(args.sets)
    if args.sticks:
        from .live.replay import run_replay
        return run_replay(args, d, sets)
    options = dict(t_end=number(args.t_end, "--t-end"), dt=number(args.dt, "--dt"), solver=args.solver)
    instances = _monte_carlo(args, d, sets, options, _sweep_instances(args))
    # the default folder is named by the diagram: checked at load, and again here, where it is made
    out = Path(args.out) if args.out else path_inside("out", d.name, "the output folder")
    if instances is not None and len(instances) <= runner.ONE_BY_ONE_MAX and runner.traces_kept(args):
        plans = [compile(d, params={**sets, **inst}, **options) for inst in instances]
        _print_warnings(d, args)
        if not args.force:
            runner.check_output_size(d, plans, args)
        return runner.run_one_by_one(args, d, plans, instances, out)
    plan = compile(d, params=sets, batch=instances, **options)
    _print_warnings(d, args)
    if not args.force:
        runner.check_output_size(d, [plan], args)
    return runner.run_batch(args, d, plan, out) if plan.n > 1 else runner.run_single(args, d, plan, out)


def cmd_blocks(args: argparse.Namespace) -> int:
    from ..model import registry
    import shutil
    from .docs import block_reference, block_table
    width = shutil.get_terminal_size().columns - 1  # $COLUMNS, the terminal, or 80 columns
    if args.type is None:
        print(block_table(width))
        return EXIT_OK
    cls = registry.get(args.type)
    if cls is None:
        raise DiagramError(f"unknown block type '{args.type}'", Location("<command line>"),
                           hint=registry.suggest(args.type))
    print(block_reference(cls, width))
    return EXIT_OK


def cmd_compile(args: argparse.Namespace) -> int:
    from ..plan.codegen import generate
    from ..plan.compiler import compile
    from ..format.diagram import load
    if args.batch < 1:
        raise DiagramError("--batch must be at least 1", Location("<command line>"))
    limits.check_instances(args.batch, Location("<command line>"), "--batch")
    plan = compile(load(args.diagram), params=parse_sets(args.sets), t_end=number(args.t_end, "--t-end"),
                   dt=number(args.dt, "--dt"), solver=args.solver,
                   batch=args.batch if args.batch > 1 else None)
    print(generate(plan).source, end="")
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    from ..output.plotting import require_matplotlib
    require_matplotlib()
    if args.out:
        _check_folder_path(Path(args.out), f"--out {args.out}", "the figures")
    folder = Path(args.outdir)
    instances = folder / "instances"
    signals = any((folder / f"signals.{f}").exists() for f in ("csv", "npz", "parquet"))
    if not signals and not instances.is_dir() and (folder / "summary.csv").is_file():
        return _plot_ensemble(args, folder)  # a Monte Carlo run without --keep-traces: its metrics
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


def _check_folder_path(folder: Path, option: str, what: str) -> None:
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
    """`blockrun plot` of a sweep or Monte Carlo folder: all instances in the diagram's panels."""
    from ..output.ensemble import plot_ensemble
    from ..output.plotting import read_run
    members = _sweep_instances_of(folder) if (folder / "instances").is_dir() else []
    if members:
        info, _ = read_run(members[0])
    else:
        try:
            info = json.loads((folder / "run.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            info = {}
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


def cmd_graph(args: argparse.Namespace) -> int:
    from ..format.diagram import load
    from ..output.graph import build_graph, format_for, render
    fmt = format_for(args.output, args.format)
    to_stdout = args.output == "-"
    if to_stdout and fmt in ("svg", "png") and args.format:
        raise DiagramError(f"-o - writes text: use --format dot or --format mermaid, not {fmt}",
                           Location("<command line>"), hint="or give a file name: -o diagram.svg")
    if to_stdout and not args.format:
        fmt = "dot"
    g = build_graph(load(args.diagram), expand=args.expand)
    data, made = render(g, fmt)
    if to_stdout:
        sys.stdout.write(data if isinstance(data, str) else data.decode())
        return EXIT_OK
    path = Path(args.output)
    if made != fmt:  # svg/png asked for, but Graphviz's dot program is not installed
        path = path.with_suffix(".dot")
    from ..output.recording import _atomic_write
    _check_folder_path(path.parent, f"-o {args.output}", "the picture")
    payload = data.encode("utf-8") if isinstance(data, str) else data
    _atomic_write(path, lambda f: f.write(payload), binary=True)  # a full disk leaves no partial picture
    if not args.quiet:
        if made != fmt:
            print(f"note: Graphviz's 'dot' program was not found, so {path} has the DOT text instead of "
                  f"{fmt.upper()}; install Graphviz (e.g. apt-get install graphviz) and run "
                  f"'dot -T{fmt} {path} -o {args.output}'", file=sys.stderr)
        print(f"{g.name}: wrote {path} ({len(g.nodes)} blocks, {len(g.wires)} wires)")
    return EXIT_OK


def cmd_fly(args: argparse.Namespace) -> int:
    from .live.fly import run_fly
    return run_fly(args)


def cmd_view(args: argparse.Namespace) -> int:
    from .live.view import run_view
    return run_view(args)


def cmd_edit(args: argparse.Namespace) -> int:
    if not args.apply:
        from .live.editor import run_editor
        return run_editor(args)
    from .edit.command import run_edit
    return run_edit(args)


def cmd_schema(args: argparse.Namespace) -> int:
    from ..format.schema import diagram_schema
    print(json.dumps(diagram_schema(), indent=2))
    return EXIT_OK


def _limits_from(args: argparse.Namespace) -> Any:
    """The --limit settings (and BLOCKRUN_LIMIT_* variables, checked here) for the command's duration."""
    try:
        limits.check_environment()
        return limits.raised(**limits.parse_assignments(getattr(args, "limits", [])))
    except limits.LimitError as exc:
        raise DiagramError(str(exc), Location("<command line>"),
                           hint="see docs/limits.md for the limits and their defaults") from None


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] not in COMMANDS and not argv[0].startswith("-"):
        argv.insert(0, "run")
    try:
        parser = _parser()
        args, extra = parser.parse_known_args(argv)
        if extra:  # reported by the command's own parser, so the hint names 'blockrun run --help'
            sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
            sub.choices.get(args.command, parser).error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # a usage error (already printed), --help or --version
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if args.command is None:
        _parser().print_help()
        return EXIT_USAGE
    handler = {"run": cmd_run, "validate": cmd_validate, "blocks": cmd_blocks, "schema": cmd_schema,
               "compile": cmd_compile, "plot": cmd_plot, "graph": cmd_graph, "fly": cmd_fly,
               "view": cmd_view, "edit": cmd_edit, "export": cmd_export}
    real_stdout = sys.stdout
    sys.stdout = _Stdout(real_stdout)  # type: ignore[assignment]
    try:
        with _limits_from(args):
            code = handler[args.command](args)
        sys.stdout.flush()  # here, so that a full or closed stdout is reported, not left to the exit
        return code
    except DiagramError as exc:
        print(exc.format(), file=sys.stderr)
        return EXIT_USAGE
    except OutputError as exc:
        print(exc.format(), file=sys.stderr)
        return EXIT_RUNTIME
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except StdoutError as exc:
        _silence_stdout(real_stdout)
        if exc.cause.errno == errno.EPIPE:  # e.g. 'blockrun blocks | head': the reader has what it wanted
            return EXIT_OK
        print(f"error: cannot write to standard output: {exc.cause.strerror or exc.cause}", file=sys.stderr)
        return EXIT_RUNTIME
    except OSError as exc:  # reading or writing a file outside the output folder (e.g. the figures' folder)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_RUNTIME
    finally:
        sys.stdout = real_stdout


class StdoutError(Exception):
    """Writing to standard output failed (a closed pipe, a full device: '> /dev/full')."""

    def __init__(self, cause: OSError) -> None:
        super().__init__(str(cause))
        self.cause = cause


class _Stdout:
    """sys.stdout, but a failed write raises StdoutError, so that it is told apart from the
    failure of a file the command writes."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except OSError as exc:
            raise StdoutError(exc) from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except OSError as exc:
            raise StdoutError(exc) from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _silence_stdout(stream: Any) -> None:
    """Point stdout's file at /dev/null, so that what is still buffered is dropped quietly at the
    exit (instead of 'Exception ignored ... BrokenPipeError' and exit code 120)."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), stream.fileno())
    except (OSError, ValueError, AttributeError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
