"""The ``blockrun`` command line's argument parsers: the top level and one per subcommand.

What each option means is said in its help text (``blockrun run --help``); `cli.main`
dispatches the parsed arguments to the subcommand.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

from ..backends import BACKENDS
from ..model.solvers import SOLVER_NAMES
from ..base.version import __version__
from .runner import EXIT_USAGE

COMMANDS = ("run", "validate", "blocks", "schema", "compile", "plot", "graph", "fly", "view", "edit", "export")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one '<command line>: error: ...' line and a hint, like every
    other error (argparse would print the whole usage text first)."""

    def error(self, message: str) -> Any:
        print(f"<command line>: error: {message}\n  hint: see '{self.prog} --help'", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand (``blockrun run``, ``validate``, ``fly``, ...)."""
    ap = _Parser(prog="blockrun", description="Fixed-step block-diagram simulation from YAML.",
                                 epilog="'blockrun DIAGRAM.yaml' is short for 'blockrun run DIAGRAM.yaml'.")
    ap.add_argument("--version", action="version", version=f"blockrun {__version__}")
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
    run.add_argument("--backend", choices=BACKENDS, default=None,
                     help="auto (the default, or $BLOCKRUN_BACKEND when set): c for one instance where a C "
                          "compiler is found and every block has C code, else fused (the same numbers either "
                          "way); fused: generated straight-line Python; interpreted: the reference "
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
                     help="with --monte-carlo or a sweep: also write every instance's signals as the Parquet "
                          "dataset traces/instance=K/part-0.parquet (with pyarrow), and for up to 20 instances "
                          "into instances/NNN/; without it a Monte Carlo run writes only summary.csv (and "
                          "summary.parquet: values, metrics, final values) and run.json")
    run.add_argument("--seed", type=int, default=0, metavar="S",
                     help="with --monte-carlo: the base seed of every draw (default 0; recorded in run.json)")
    run.add_argument("--executor", choices=("local", "dask"), default="local",
                     help="where a batch (--sweep, --sweep-file, --monte-carlo) runs: local (default, this "
                          "process) or dask: in chunks on a Dask cluster (pip install 'blockrun[dask]'; "
                          "docs/scale.md), same results")
    run.add_argument("--scheduler", metavar="tcp://HOST:PORT|FILE",
                     help="with --executor dask: a running Dask scheduler's address or scheduler file "
                          "(default: start a LocalCluster on this machine)")
    run.add_argument("--workers", type=int, metavar="N",
                     help="with --executor dask and no --scheduler: the LocalCluster's worker processes "
                          "(default: one per core)")
    run.add_argument("--chunk", type=int, metavar="N",
                     help="with --executor dask: instances per task (default: about 4 tasks per worker, of at least "
                          "500 instances, at least one task per worker)")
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
    fly.add_argument("--backend", choices=[b for b in BACKENDS if b != "auto"], default="fused",
                     help="fused (default), numba (pip install 'blockrun[fast]'), c (the system C compiler) "
                          "or interpreted, as for run")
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

    from .exportcmd import add_parser as add_export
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
