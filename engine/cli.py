"""The ``blockrun`` command line.

    blockrun DIAGRAM.yaml [options]     same as 'blockrun run'
    blockrun run DIAGRAM.yaml [--t-end T] [--dt DT] [--solver S] [--set NAME=VALUE]...
                 [--out DIR] [--format csv|npz] [--plot] [--plot-format png|svg|pdf] [--quiet]
    blockrun validate DIAGRAM.yaml [--set NAME=VALUE]...
    blockrun blocks [TYPE]
    blockrun schema
    blockrun compile DIAGRAM.yaml --emit python    the generated fused step code
    blockrun plot OUTDIR [--format png|svg|pdf] [--out DIR] [--diagram FILE]   figures of a run
    blockrun graph DIAGRAM.yaml -o FILE [--format svg|png|dot|mermaid] [--expand]   its picture

Exit codes: 0 ok, 1 runtime failure, 2 invalid diagram or usage.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import signal
import sys
import time
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any, Sequence

from .errors import DiagramError, Location, SimulationFault

COMMANDS = ("run", "validate", "blocks", "schema", "compile", "plot", "graph")
EXIT_OK, EXIT_RUNTIME, EXIT_USAGE = 0, 1, 2


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="blockrun", description="Fixed-step block-diagram simulation from YAML.",
                                 epilog="'blockrun DIAGRAM.yaml' is short for 'blockrun run DIAGRAM.yaml'.")
    ap.add_argument("--version", action="version", version=f"blockrun {_version('blockrun')}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    def overrides(p: argparse.ArgumentParser) -> None:
        p.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE",
                       help="override a param ('k1_z=8') or a block parameter ('kx.gain=-4'); repeatable; "
                            "VALUE may be an expression")
        p.add_argument("--t-end", dest="t_end", metavar="T", help="end time in seconds")
        p.add_argument("--dt", metavar="DT", help="base step in seconds")
        p.add_argument("--solver", choices=("euler", "heun", "rk4"), help="fixed-step solver")

    run = sub.add_parser("run", help="run a diagram and write its recorded signals")
    run.add_argument("diagram", help="diagram file (.yaml)")
    overrides(run)
    run.add_argument("--out", metavar="DIR", help="output folder (default out/<diagram name>/)")
    run.add_argument("--format", choices=("csv", "npz"), default="csv", help="signals file format")
    run.add_argument("--plot", action="store_true",
                     help="after the run, draw the diagram's plots (or every recorded signal) into the "
                          "output folder (needs matplotlib: pip install 'blockrun[plot]')")
    run.add_argument("--plot-format", dest="plot_format", choices=("png", "svg", "pdf"), default="png",
                     help="figure file format for --plot (default png)")
    run.add_argument("--quiet", "-q", action="store_true",
                     help="print nothing but errors (no summary, no progress bar)")
    run.add_argument("--backend", choices=("fused", "interpreted", "numba"), default="fused",
                     help="fused: generated straight-line code (default); interpreted: the reference "
                          "interpreter, block by block; numba: the fused code compiled to machine code "
                          "(pip install 'blockrun[fast]'; cached on disk)")
    run.add_argument("--on-fault", dest="on_fault", choices=("stop", "warn"), default="stop",
                     help="stop (default): a NaN/Inf stops the run with exit 1; warn: keep going, "
                          "count the faulty steps in run.json (runs the reference interpreter)")
    run.add_argument("--record-every", dest="record_every", type=int, default=1, metavar="K",
                     help="record every K-th step (and the last one); default 1")
    run.add_argument("--sweep", action="append", default=[], metavar="NAME=V1,V2,...",
                     help="run a batch: one instance per value (repeat for a grid of every "
                          "combination); NAME as for --set, values may be expressions")
    run.add_argument("--sweep-file", dest="sweep_file", metavar="FILE.csv",
                     help="run a batch: a CSV file whose header names params and whose rows are instances")

    val = sub.add_parser("validate", help="check a diagram without running it")
    val.add_argument("diagram")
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
    plot.add_argument("--diagram", metavar="FILE",
                      help="take the 'plots:' section from this diagram (default: the run's, from run.json)")
    plot.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")

    graph = sub.add_parser("graph", help="draw the block diagram (Graphviz SVG/PNG, DOT or Mermaid)")
    graph.add_argument("diagram")
    graph.add_argument("-o", "--output", required=True, metavar="FILE",
                       help="picture file; '-' writes DOT or Mermaid text to stdout")
    graph.add_argument("--format", choices=("svg", "png", "dot", "mermaid"),
                       help="picture format (default: from FILE's suffix, else svg)")
    graph.add_argument("--expand", action="store_true",
                       help="draw the blocks inside subsystems (default: a subsystem is one box)")
    graph.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    return ap


def _parse_sets(sets: Sequence[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in sets:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or not name or not value.strip():
            raise DiagramError(f"--set {item!r}: expected NAME=VALUE", Location("<command line>"),
                               hint="for example --set k1_z=8 or --set kx.gain=-4")
        value = value.strip()
        if value.startswith("["):  # a vector or matrix: YAML flow syntax, e.g. [1, 2, deg(30)]
            from .yamlio import parse_yaml
            parsed = parse_yaml(value, "<command line>")
            if not isinstance(parsed, list):
                raise DiagramError(f"--set {item!r}: expected a list like [1, 2, 3]", Location("<command line>"))
            out[name] = _plain(parsed)
        else:
            out[name] = value
    return out


def _plain(value: Any) -> Any:
    return [_plain(v) for v in value] if isinstance(value, list) else value


def _number(text: str | None, what: str) -> float | None:
    if text is None:
        return None
    from .expr import ExprError, evaluate, parse
    try:
        parsed = parse(text)
        if parsed.names:
            raise ExprError(f"unknown name '{sorted(parsed.names)[0]}'")
        return float(evaluate(parsed, {}))
    except (ExprError, TypeError, ValueError):
        raise DiagramError(f"{what} {text!r} is not a number", Location("<command line>"),
                           hint=f"for example {what} 0.01 (an expression such as 1/200 is fine)") from None


def _versions() -> dict[str, str]:
    return {"blockrun": _version("blockrun"), "python": platform.python_version(),
            "numpy": _version("numpy"), "networkx": _version("networkx"),
            "pydantic": _version("pydantic"), "pyyaml": _version("PyYAML")}


def _split_values(text: str) -> list[str]:
    """Split 'a,b,min(c, d)' at the commas outside parentheses."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        depth += (ch in "([") - (ch in ")]")
        if ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    parts.append(cur.strip())
    return parts


def _sweep_instances(args: argparse.Namespace) -> list[dict[str, str]] | None:
    """The batch of a --sweep grid or a --sweep-file, or None for a single run."""
    sweeps = getattr(args, "sweep", []) or []
    file = getattr(args, "sweep_file", None)
    if sweeps and file:
        raise DiagramError("give --sweep or --sweep-file, not both", Location("<command line>"))
    if file:
        import csv
        try:
            with open(file, newline="", encoding="utf-8") as f:
                rows = list(csv.reader(f))
        except OSError as exc:
            raise DiagramError(f"--sweep-file {file}: {exc.strerror}", Location("<command line>")) from None
        rows = [r for r in rows if any(c.strip() for c in r)]
        if len(rows) < 2:
            raise DiagramError(f"--sweep-file {file}: needs a header line and at least one row",
                               Location(file, 1, 1), hint="e.g. 'k1_z,k2_z' then '2,10' and '8,6'")
        names = [c.strip() for c in rows[0]]
        out = []
        for i, row in enumerate(rows[1:], start=2):
            if len(row) != len(names):
                raise DiagramError(f"row has {len(row)} values for {len(names)} columns", Location(file, i, 1))
            out.append({n: v.strip() for n, v in zip(names, row)})
        return out
    if not sweeps:
        return None
    import itertools
    axes = []
    for item in sweeps:
        name, eq, values = item.partition("=")
        vals = [v for v in _split_values(values)] if eq else []
        if not name.strip() or not vals or any(not v for v in vals):
            raise DiagramError(f"--sweep {item!r}: expected NAME=V1,V2,...", Location("<command line>"),
                               hint="for example --sweep k1_z=1,2,4,8")
        axes.append([(name.strip(), v) for v in vals])
    return [dict(combo) for combo in itertools.product(*axes)]


def _compile(args: argparse.Namespace) -> tuple[Any, Any]:
    from .compiler import compile
    from .diagram import load
    d = load(args.diagram)
    plan = compile(d, params=_parse_sets(args.sets), t_end=_number(args.t_end, "--t-end"),
                   dt=_number(args.dt, "--dt"), solver=args.solver, batch=_sweep_instances(args))
    return d, plan


def cmd_validate(args: argparse.Namespace) -> int:
    _, plan = _compile(args)
    print(f"{args.diagram}: ok ({len(plan.nodes)} blocks, {plan.nx} continuous states, "
          f"{plan.n_steps} steps of {plan.dt:g} s, {plan.solver.name})")
    return EXIT_OK


def cmd_run(args: argparse.Namespace) -> int:
    from .recording import Recording, write_json, write_npz
    if args.plot:  # before the run, not after minutes of it
        from .plotting import require_matplotlib
        require_matplotlib()
    if args.record_every < 1:
        raise DiagramError("--record-every must be at least 1", Location("<command line>"))
    d, plan = _compile(args)
    out = Path(args.out) if args.out else Path("out") / plan.name
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DiagramError(f"--out {out}: cannot create the output folder ({exc.strerror})",
                           Location("<command line>"), hint="choose a folder path that is not a file") from None
    if args.on_fault == "warn" and args.backend != "interpreted":
        args.backend = "interpreted"  # the interpreter's numpy semantics carry NaN/Inf on
    if args.backend == "numba":
        from .numba_backend import BackendUnavailable, NumbaSimulation
        try:
            sim: Any = NumbaSimulation(plan)
        except BackendUnavailable as exc:
            raise DiagramError(f"--backend numba: {exc}", Location("<command line>"),
                               hint="use --backend fused (the default)") from None
    elif args.backend == "fused":
        from .fused import FusedSimulation
        sim = FusedSimulation(plan)
    else:
        from .simulation import Simulation
        sim = Simulation(plan)
    from .recording import CsvStream
    streamed = plan.n == 1 and args.format == "csv"
    rec = Recording(plan, CsvStream(out / "signals.csv", Recording(plan).header()) if streamed else None)
    status, message, code = "ok", "", EXIT_OK
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    t0 = time.perf_counter()

    # SIGINT and SIGTERM ask the run to stop at the next chunk boundary, so that every
    # sample computed so far is kept and written (never lost between two chunks)
    requested: list[str] = []

    def on_signal(signum: int, frame: Any) -> None:
        requested.append(signal.Signals(signum).name)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    from .progress import progress_for
    bar = progress_for(sys.stderr, plan.dt, quiet=args.quiet, start=sim.k)
    try:
        extra = {"on_fault": "warn"} if args.on_fault == "warn" else {}
        sim.run(recording=rec, progress=bar, stop=lambda: bool(requested), record_every=args.record_every,
                **extra)
    except SimulationFault as exc:
        status, message, code = "failed", exc.format(), EXIT_RUNTIME
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        if bar is not None:
            bar.close()
    if requested and status == "ok":
        status, message, code = "interrupted", f"interrupted by {requested[0]}", 130
    if getattr(sim, "faults", 0) and not args.quiet:
        print(f"warning: {sim.faults} recorded steps had NaN or Inf values; the first: "
              f"{sim.first_fault.format().splitlines()[0]}", file=sys.stderr)
    wall = time.perf_counter() - t0
    previous = _previous_status(out / "run.json")
    if streamed:
        rec.close()
    elif plan.n > 1:
        _write_sweep(rec, plan, out, args)
    else:
        write_npz(rec, out / "signals.npz")
    info = {
        "diagram": str(args.diagram), "diagram_path": str(Path(args.diagram).resolve()), "name": plan.name,
        "sha256": hashlib.sha256(d.source_text.encode()).hexdigest(),
        "status": status, "message": message, "started": started,
        "t_end": plan.t_end, "t_final": rec.last_time,
        "steps": sim.k, "dt": plan.dt, "solver": plan.solver.name, "batch": plan.n,
        "backend": args.backend,
        "params": {k: v for k, v in plan.params[0].items()}, "overrides": dict(plan.overrides[0]),
        "record_every": args.record_every, "on_fault": args.on_fault,
        "faults": getattr(sim, "faults", 0),
        "first_fault": getattr(sim, "first_fault", None) and sim.first_fault.format(),
        "instances": [dict(o) for o in plan.overrides] if plan.n > 1 else None,
        "columns": rec.header(), "rows": len(rec), "format": args.format,
        "wall_time_s": round(wall, 6), "versions": _versions(), "platform": platform.platform(),
    }
    write_json(info, out / "run.json")
    if status != "ok":
        print(message, file=sys.stderr)
        last = rec.last_time if rec.last_time is not None else sim.t
        print(f"note: kept the {len(rec)} samples recorded up to t = {last:.9g} s in {out}/", file=sys.stderr)
        if previous == "ok":
            print(f"note: this replaced the results of an earlier successful run in {out}/",
                  file=sys.stderr)
    elif not args.quiet:
        rate = sim.k / wall if wall > 0 else float("inf")
        print(f"{plan.name}: {sim.k} steps to t = {sim.t:g} s in {wall:.3f} s "
              f"({rate:,.0f} steps/s, {plan.t_end / wall if wall > 0 else float('inf'):,.1f}x real time); "
              + (f"wrote {plan.n} instances to {out}/instances/ and {out}/summary.csv" if plan.n > 1
                 else f"wrote {out}/signals.{args.format}"))
    if args.plot and plan.n > 1:
        print(f"note: --plot draws single runs; plot an instance with 'blockrun plot {out}/instances/000'",
              file=sys.stderr)
    elif args.plot:
        from .plotting import from_recording, plot_run, read_signals
        if len(rec):
            signals = read_signals(out / "signals.csv") if streamed else from_recording(rec)
            paths = plot_run(d.plots, signals, out, args.plot_format, plan.name)
            if not args.quiet:
                print(f"{plan.name}: wrote {len(paths)} figure{'s' * (len(paths) != 1)}: "
                      + ", ".join(str(p) for p in paths))
        elif not args.quiet:
            print("note: nothing was recorded, so there is nothing to plot", file=sys.stderr)
    return code


def _write_sweep(rec: Any, plan: Any, out: Path, args: argparse.Namespace) -> None:
    """One trace set per instance (instances/NNN/), and summary.csv: the swept values and the
    final value of every recorded column, one line per instance."""
    from .recording import _atomic_write, write_csv, write_json
    names = sorted({k for o in plan.overrides for k in o})
    for i in range(plan.n):
        folder = out / "instances" / f"{i:03d}"
        write_csv(rec, folder / "signals.csv", instance=i)
        write_json({"diagram": str(args.diagram), "diagram_path": str(Path(args.diagram).resolve()),
                    "name": plan.name, "instance": i, "overrides": dict(plan.overrides[i]),
                    "params": plan.params[i], "status": "see ../../run.json"}, folder / "run.json")
    header = ["instance"] + names + [f"final {c}" for c in rec.header()[1:]]

    def write(f: Any) -> None:
        f.write(",".join(header) + "\n")
        for i in range(plan.n):
            table = rec.table(i)
            final = [repr(float(v)) for v in table[-1, 1:]] if len(table) else []
            f.write(",".join([str(i)] + [str(plan.overrides[i].get(n, "")) for n in names] + final) + "\n")
    _atomic_write(out / "summary.csv", write)


def _previous_status(path: Path) -> str | None:
    try:
        return json.loads(path.read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        return None


def cmd_blocks(args: argparse.Namespace) -> int:
    from . import registry
    from .docs import block_reference, block_table
    if args.type is None:
        print(block_table())
        return EXIT_OK
    cls = registry.get(args.type)
    if cls is None:
        raise DiagramError(f"unknown block type '{args.type}'", Location("<command line>"),
                           hint=registry.suggest(args.type))
    print(block_reference(cls))
    return EXIT_OK


def cmd_compile(args: argparse.Namespace) -> int:
    from .codegen import generate
    from .compiler import compile
    from .diagram import load
    if args.batch < 1:
        raise DiagramError("--batch must be at least 1", Location("<command line>"))
    plan = compile(load(args.diagram), params=_parse_sets(args.sets), t_end=_number(args.t_end, "--t-end"),
                   dt=_number(args.dt, "--dt"), solver=args.solver,
                   batch=args.batch if args.batch > 1 else None)
    print(generate(plan).source, end="")
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    from .diagram import load
    from .plotting import diagram_candidates, plot_run, read_run, require_matplotlib
    require_matplotlib()
    folder = Path(args.outdir)
    info, signals = read_run(folder)
    plots, name = None, str(info.get("name", "")) or folder.name
    notes = []
    if args.diagram:
        plots = load(args.diagram).plots
    else:
        found = next((p for p in diagram_candidates(info) if p.is_file()), None)
        if found is None:
            notes.append(f"note: the run's diagram ({info.get('diagram', 'not named in run.json')}) was not "
                         "found; plotting every recorded signal (--diagram FILE gives its plots)")
        else:
            d = load(found)
            plots = d.plots
            if info.get("sha256") and hashlib.sha256(d.source_text.encode()).hexdigest() != info["sha256"]:
                notes.append(f"note: {found} changed since the run; its current 'plots:' section is used")
    if not len(signals.time):
        raise DiagramError(f"{folder}: the run recorded no samples, so there is nothing to plot",
                           Location("<command line>"), hint="check the diagram's 'record' section")
    paths = plot_run(plots, signals, Path(args.out) if args.out else folder, args.format, name)
    if not args.quiet:
        for note in notes:
            print(note, file=sys.stderr)
        print(f"{name}: wrote {len(paths)} figure{'s' * (len(paths) != 1)}: " + ", ".join(str(p) for p in paths))
    return EXIT_OK


def cmd_graph(args: argparse.Namespace) -> int:
    from .diagram import load
    from .graph import build_graph, format_for, render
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
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, str):
            path.write_text(data, encoding="utf-8")
        else:
            path.write_bytes(data)
    except OSError as exc:
        raise DiagramError(f"-o {args.output}: cannot write ({exc.strerror})", Location("<command line>")) from None
    if not args.quiet:
        if made != fmt:
            print(f"note: Graphviz's 'dot' program was not found, so {path} has the DOT text instead of "
                  f"{fmt.upper()}; install Graphviz (e.g. apt-get install graphviz) and run "
                  f"'dot -T{fmt} {path} -o {args.output}'", file=sys.stderr)
        print(f"{g.name}: wrote {path} ({len(g.nodes)} blocks, {len(g.wires)} wires)")
    return EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    from .schema import diagram_schema
    print(json.dumps(diagram_schema(), indent=2))
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] not in COMMANDS and not argv[0].startswith("-"):
        argv.insert(0, "run")
    args = _parser().parse_args(argv)
    if args.command is None:
        _parser().print_help()
        return EXIT_USAGE
    handler = {"run": cmd_run, "validate": cmd_validate, "blocks": cmd_blocks, "schema": cmd_schema,
               "compile": cmd_compile, "plot": cmd_plot, "graph": cmd_graph}
    try:
        return handler[args.command](args)
    except DiagramError as exc:
        print(exc.format(), file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
