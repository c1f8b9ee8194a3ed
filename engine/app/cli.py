"""The ``blockrun`` command line.

    blockrun DIAGRAM.yaml [options]     same as 'blockrun run'
    blockrun run DIAGRAM.yaml [--t-end T] [--dt DT] [--solver S] [--set NAME=VALUE]...
                 [--out DIR] [--format csv|npz|parquet] [--plot] [--plot-format png|svg|pdf] [--quiet]
                 [--sweep NAME=V1,V2,...]... [--sweep-file FILE.csv] [--record-every K] [--force]
                 [--limit NAME=VALUE]... [--backend auto|fused|numba|c|interpreted]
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

This module is the dispatch (`main`) and the small subcommands; the parsers are in
`cliparser`, the --sweep/--monte-carlo batch in `batchargs`, ``blockrun plot`` in `cmdplot`,
and ``blockrun run`` hands a `RunOptions` to the runner (`runner`, `sweeprun`).
"""
from __future__ import annotations

import argparse
import dataclasses
import errno
import json
import os
import sys
from pathlib import Path
from typing import Any, Sequence

from ..base import limits
from ..base.errors import DiagramError, Location, OutputError
from ..base.names import path_inside
from .batchargs import check_executor_options, dask_drive_for, monte_carlo_instances, sweep_instances
from .clistdout import StdoutError, Stdout, silence_stdout
from .cliparser import COMMANDS, build_parser
from .cmdline import number, parse_sets
from .cmdplot import check_folder_path, cmd_plot
from .runner import EXIT_OK, EXIT_RUNTIME, EXIT_USAGE
from .runoptions import RunOptions


def _compile(args: argparse.Namespace, path: str | None = None) -> tuple[Any, Any]:
    from ..plan.compiler import compile
    from ..format.diagram import load
    d = load(args.diagram if path is None else path)
    plan = compile(d, params=parse_sets(args.sets), t_end=number(args.t_end, "--t-end"),
                   dt=number(args.dt, "--dt"), solver=args.solver, batch=sweep_instances(args))
    return d, plan


def _print_warnings(d: Any, plans: Sequence[Any], args: argparse.Namespace) -> None:
    """The diagram's load warnings and its plans' compile warnings (units across wires) on stderr,
    as ``file:line:col: warning: ...``, each once (not with --quiet)."""
    if not getattr(args, "quiet", False):
        for w in dict.fromkeys([*d.warnings, *(w for plan in plans for w in plan.warnings)]):
            print(w.format(), file=sys.stderr)


def run_options(args: argparse.Namespace, monte_carlo: dict | None = None) -> RunOptions:
    """The runner's options from the parsed arguments of ``blockrun run`` (`monte_carlo`: what
    run.json says about the draws of --monte-carlo, None without)."""
    return RunOptions(diagram=str(args.diagram), backend=run_backend(args), format=args.format,
                      record_every=args.record_every, on_fault=args.on_fault, quiet=args.quiet,
                      plot=args.plot, plot_format=args.plot_format,
                      keep_traces=not args.monte_carlo or args.keep_traces, monte_carlo=monte_carlo,
                      trace_dataset=args.keep_traces)


def cmd_export(args: argparse.Namespace) -> int:
    from .exportcmd import cmd_export as export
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
        _print_warnings(d, [plan], args)
        print(f"{path}: ok ({len(plan.nodes)} blocks, {plan.nx} continuous states, "
              f"{plan.n_steps} steps of {plan.dt:g} s, {plan.solver.name})")
    if failed and len(args.diagrams) > 1:
        print(f"{failed} of {len(args.diagrams)} diagrams are invalid", file=sys.stderr)
    return EXIT_USAGE if failed else EXIT_OK


def run_backend(args: argparse.Namespace) -> str:
    """``blockrun run``'s backend: --backend, else $BLOCKRUN_BACKEND, else auto; auto is fused
    for a replay and where no C compiler is found (and for a sweep run one by one: `cmd_run`)."""
    from ..backends import BACKENDS, ENV
    backend = args.backend
    if backend is None:
        backend = os.environ.get(ENV, "").strip() or "auto"
        if backend not in BACKENDS:
            raise DiagramError(f"environment variable {ENV}={os.environ[ENV]!r}: expected one of "
                               f"{', '.join(BACKENDS)}", Location("<command line>"),
                               hint=f"unset {ENV} (the default is auto) or set it to one of those; "
                                    f"--backend overrides it")
    if backend == "auto":
        from ..backends.auto import may_use_c
        if args.sticks or not may_use_c():
            backend = "fused"
    return backend


def cmd_run(args: argparse.Namespace) -> int:
    from . import runner
    args.backend = run_backend(args)  # chosen once, before anything runs
    if args.plot:  # before the run, not after minutes of it
        from ..output.plotting import require_matplotlib
        require_matplotlib()
    if args.record_every < 1:
        raise DiagramError("--record-every must be at least 1", Location("<command line>"))
    from ..output.parquet import check_format_available
    check_format_available(args.format, "--format csv (the default) or npz")
    sets = parse_sets(args.sets)
    if not (args.sticks or args.sweep or args.sweep_file or args.monte_carlo or args.vary):
        return _run_one(args, sets)
    from ..plan.compiler import compile
    from ..format.diagram import load
    d = load(args.diagram)
    if args.sticks:
        from .live.replay import run_replay
        return run_replay(args, run_options(args), d, sets)
    options = dict(t_end=number(args.t_end, "--t-end"), dt=number(args.dt, "--dt"), solver=args.solver)
    instances, drawn = monte_carlo_instances(args, d, sets, options, sweep_instances(args))
    opts = run_options(args, drawn)
    # the default folder is named by the diagram: checked at load, and again here, where it is made
    out = Path(args.out) if args.out else path_inside("out", d.name, "the output folder")
    check_executor_options(args, instances)
    from .sweeprun import runs_one_by_one
    small = instances is not None and runs_one_by_one(len(instances), opts.keep_traces)
    opts = dataclasses.replace(opts, instance_folders=small or not opts.trace_dataset,
                               # one by one, each instance would build a C library of its own
                               backend="fused" if small and opts.backend == "auto" else opts.backend)
    if small and args.executor == "local":
        plans = [compile(d, params={**sets, **inst}, **options) for inst in instances]
        _print_warnings(d, plans, args)
        if not args.force:
            runner.check_output_size(d, plans, opts)
        from .sweeprun import run_one_by_one
        return run_one_by_one(opts, d, plans, instances, out)
    drive = dask_drive_for(args, opts, d, sets, options, instances)
    if drive is not None and len(instances) > 1:
        return _run_on_dask(args, opts, d, sets, options, instances, out, drive)
    plan = compile(d, params=sets, batch=instances, **options)
    _print_warnings(d, [plan], args)
    if not args.force:
        runner.check_output_size(d, [plan], opts)
    if plan.n > 1:
        return runner.run_batch(opts, d, plan, out)
    return runner.run_single(opts, d, plan, out)


def _run_on_dask(args: argparse.Namespace, opts: Any, d: Any, sets: dict, options: dict, instances: list[dict],
                 out: Path, drive: Any) -> int:
    """A batch on Dask: this process compiles its first instance only (the structure, record,
    settings and warnings of every instance; the output size and the metrics are checked on it
    before a cluster starts), and the workers compile and run the chunks (app/remotebatch.py)."""
    from . import runner
    from .remotebatch import BatchOutline
    from ..plan.compiler import compile
    try:
        first = compile(d, params={**sets, **instances[0]}, **options)
        _print_warnings(d, [first], args)
        if not args.force:
            runner.check_output_size(d, [first], opts, instances=len(instances))
        if d.metrics:
            from ..format.metrics import MetricsAccumulator
            MetricsAccumulator(d.metrics, first)  # a metric over a vector or a non-number is refused here
        drive.start()
        return runner.run_batch(opts, d, BatchOutline(first, [{**sets, **i} for i in instances]), out, drive=drive)
    finally:
        drive.close()


def _run_one(args: argparse.Namespace, sets: dict) -> int:
    """A single run: the diagram loaded, compiled and its fused, C or numba code generated (auto:
    C, and fused only for a plan without C code), or all of it from the compile cache
    (engine/backends/compilecache.py) when nothing they depend on changed."""
    from . import runner
    from ..backends.compilecache import compiled
    options = dict(t_end=number(args.t_end, "--t-end"), dt=number(args.dt, "--dt"), solver=args.solver)
    check_executor_options(args, None)
    with runner.cache_warnings_to_stderr():
        made = compiled(args.diagram, sets, options, fused=args.backend in ("fused", "auto"),
                        c=args.backend in ("c", "auto"), numba=args.backend == "numba")
    d, plan = made.diagram, made.plan
    out = Path(args.out) if args.out else path_inside("out", d.name, "the output folder")
    _print_warnings(d, [plan], args)
    opts = run_options(args)
    if not args.force:
        runner.check_output_size(d, [plan], opts)
    return runner.run_single(opts, d, plan, out, generated=made)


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


def cmd_graph(args: argparse.Namespace) -> int:
    from ..format.diagram import load
    from ..output.graph import build_graph
    from ..output.picture import format_for, render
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
    from ..output.atomic import atomic_write
    check_folder_path(path.parent, f"-o {args.output}", "the picture")
    payload = data.encode("utf-8") if isinstance(data, str) else data
    atomic_write(path, lambda f: f.write(payload), binary=True)  # a full disk leaves no partial picture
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


BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def one_blas_thread() -> None:
    """Before numpy loads: its OpenBLAS to one thread unless the user chose a number. OpenBLAS
    starts a thread per core at import and they spin (about 0.1 s of CPU on two cores) for
    matrix products of 3x3 and 4x4; numba's parallel batches have threads of their own."""
    if "numpy" not in sys.modules and not any(os.environ.get(v) for v in BLAS_THREADS):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def main(argv: Sequence[str] | None = None) -> int:
    one_blas_thread()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] not in COMMANDS and not argv[0].startswith("-"):
        argv.insert(0, "run")
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if extra:  # reported by the command's own parser, so the hint names 'blockrun run --help'
            sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
            sub.choices.get(args.command, parser).error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # a usage error (already printed), --help or --version
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if args.command is None:
        build_parser().print_help()
        return EXIT_USAGE
    handler = {"run": cmd_run, "validate": cmd_validate, "blocks": cmd_blocks, "schema": cmd_schema,
               "compile": cmd_compile, "plot": cmd_plot, "graph": cmd_graph, "fly": cmd_fly,
               "view": cmd_view, "edit": cmd_edit, "export": cmd_export}
    real_stdout = sys.stdout
    sys.stdout = Stdout(real_stdout)  # type: ignore[assignment]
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
        silence_stdout(real_stdout)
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
