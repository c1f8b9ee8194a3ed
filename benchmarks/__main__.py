"""Run the benchmark suite: ``python -m benchmarks [--quick] [--out DIR]`` from the repository root.

Prints the results as Markdown and writes DIR/results.csv and DIR/results.md
(default benchmarks/results). See benchmarks/README.md for what each number means.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from . import bench_batch, bench_chain, bench_quad, bench_startup
from .common import ROOT, Row, machine, markdown_table, write_csv

WORKLOADS = {"chain": bench_chain, "quad": bench_quad, "batch": bench_batch, "startup": bench_startup}


def _commit() -> str:
    """The checked-out commit (read only), marked when the work tree has changes."""
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return rev + (" with uncommitted changes" if dirty else "")


def _document(info: dict[str, str], quick: bool, sections: list[tuple], goals: list[tuple]) -> str:
    lines = ["# blockrun benchmarks", ""]
    lines.append(f"{'Quick smoke run (--quick): few steps, numbers are rough. ' if quick else ''}"
                 f"Measured {info['date']} on {info['cpu']} ({info['cores']} logical cores), "
                 f"{info['platform']}.")
    lines.append("")
    lines.append("| " + " | ".join(["commit", "python", "blockrun", "numpy", "numba", "bdsim", "pathsim", "scipy"]) + " |")
    lines.append("|" + "---|" * 8)
    lines.append("| " + " | ".join([info["commit"], info["python"], info["blockrun"], info["numpy"], info["numba"],
                                     info["bdsim"], info["pathsim"], info["scipy"]]) + " |")
    lines += ["", "CPU times are `time.process_time()` per simulation step (per instance for batches), "
                  "median of 3 runs; set-up (compiling a diagram, numba's JIT) is not timed. "
                  "`vs X` = this system's time per step / X's (lower is faster).", ""]
    if goals:
        lines += ["## Targets", "", "| target | measured | result |", "|---|---|---|"]
        for text, measured, ok in goals:
            verdict = "not measured" if ok is None else ("met" if ok else "**missed**")
            lines.append(f"| {text} | {measured} | {verdict} |")
        lines.append("")
    for title, about, columns, rows in sections:
        lines += [f"## {title}", "", about, "", markdown_table(rows, columns), ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a fast smoke run: few steps, rough numbers")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results",
                    help="directory for results.csv and results.md (default: benchmarks/results)")
    ap.add_argument("--only", nargs="+", choices=list(WORKLOADS), metavar="WORKLOAD",
                    help=f"run only these workloads ({', '.join(WORKLOADS)})")
    args = ap.parse_args(argv)

    info = machine()
    info["commit"] = _commit()
    print(f"# {info['cpu']}, {info['cores']} cores, Python {info['python']}", file=sys.stderr)
    sections, goals, all_rows = [], [], []
    for name in args.only or list(WORKLOADS):
        mod = WORKLOADS[name]
        print(f"# running {name} ...", file=sys.stderr, flush=True)
        rows: list[Row] = mod.run(args.quick)
        print(markdown_table(rows, mod.COLUMNS), file=sys.stderr, flush=True)
        sections.append((mod.TITLE, mod.ABOUT, mod.COLUMNS, rows))
        goals += mod.targets(rows)
        all_rows += rows

    doc = _document(info, args.quick, sections, goals)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(all_rows, args.out / "results.csv", info)
    (args.out / "results.md").write_text(doc + "\n")
    print(doc)
    print(f"wrote {args.out / 'results.csv'} and {args.out / 'results.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
