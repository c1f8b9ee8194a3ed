"""Monte Carlo of quad_fl with sensor noise on Dask: ``python -m benchmarks.bench_montecarlo``.

Runs ``blockrun diagrams/quad_fl_sensors.yaml --monte-carlo N --vary m=normal(5, 0.1)
--executor dask --workers W`` on the default backend (auto: C where a compiler is found, each
flight on the scalar C code; ``--backend numba`` or ``fused`` on request) (no traces:
summary.csv and run.json, as a design study does) for each W given, as whole commands (wall
time, cluster start-up included; building the C library or numba's compilation is not: an
untimed warm-up run fills its disk cache first), and prints the wall times, the CPU seconds of
all the command's processes (client, scheduler, nannies, workers), the CPU time the hypervisor
gave to other machines meanwhile (Linux's steal time: on a shared VM the noise that hits two
busy cores harder than one), the flights per second, the speed-up from the first W to the
others, and from these what a million flights would take on 10, 100 and 1,000 workers,
assuming each worker is one core like these and that the per-flight cost stays that of the
largest W measured (no scheduler limit: Dask's overhead per task is about a millisecond, a
chunk of flights runs for seconds).

Not part of ``python -m benchmarks`` (it runs for minutes): run it on a quiet machine.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .common import ROOT

DIAGRAM = "diagrams/quad_fl_sensors.yaml"


def steal_seconds() -> float:
    """CPU seconds the hypervisor has run others on this machine's CPUs since boot (the `steal`
    field of /proc/stat, summed over the CPUs); NaN where there is no /proc/stat."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)   # the command and the processes it waited for
    return usage.ru_utime + usage.ru_stime


def run(flights: int, workers: int, t_end: float | None, chunk: int | None,
        backend: str) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds (every process of the command) and stolen seconds of one whole
    Monte Carlo command on a LocalCluster of `workers`."""
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "blockrun.engine.app.cli", "run", DIAGRAM, "--monte-carlo", str(flights),
               "--vary", "m=normal(5, 0.1)", "--seed", "1", "--executor", "dask", "--workers", str(workers),
               "--backend", backend, "--quiet", "--out", str(Path(out) / "mc")]
        if t_end is not None:
            cmd += ["--t-end", str(t_end)]
        if chunk is not None:
            cmd += ["--chunk", str(chunk)]
        t0, cpu0, steal0 = time.perf_counter(), _children_cpu(), steal_seconds()
        subprocess.run(cmd, cwd=ROOT, check=True)
        return time.perf_counter() - t0, _children_cpu() - cpu0, steal_seconds() - steal0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bench_montecarlo", description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=10_000, help="draws (default 10,000)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="LocalCluster sizes (default 1 2)")
    ap.add_argument("--t-end", type=float, default=None, help="seconds per flight (default: the diagram's 25 s)")
    ap.add_argument("--chunk", type=int, default=None, help="flights per task (default: blockrun's)")
    ap.add_argument("--backend", choices=("auto", "c", "numba", "fused"), default="auto",
                    help="the chunks' backend (default: auto, blockrun's: C where a compiler is found)")
    args = ap.parse_args(argv)
    backend = args.backend
    run(2, 1, 0.01, None, backend)  # warm-up, not timed: the C library (or numba's code) into its disk cache
    runs = {w: run(args.flights, w, args.t_end, args.chunk, backend) for w in args.workers}
    walls = {w: wall for w, (wall, _, _) in runs.items()}
    seconds = args.t_end if args.t_end is not None else 25.0
    first = args.workers[0]
    print(f"# Monte Carlo of {DIAGRAM}: {args.flights:,} flights of {seconds:g} s, sensor noise on "
          f"({os.cpu_count()} cores), --backend {backend}\n")
    print("| workers | wall time | CPU, all processes | CPU a flight | stolen by the host | flights/s | "
          f"speed-up vs {first} |")
    print("|---|---|---|---|---|---|---|")
    for w, (wall, cpu, stolen) in runs.items():
        print(f"| {w} | {wall:,.1f} s | {cpu:,.1f} s | {1000 * cpu / args.flights:.1f} ms | {stolen:,.1f} s | "
              f"{args.flights / wall:,.1f} | {walls[first] / wall:.2f}x |")
    widest = max(walls)
    per_flight_core = walls[widest] * widest / args.flights     # core-seconds per flight, start-up included
    print(f"\nA million flights at {per_flight_core:.3f} core-seconds each (measured with {widest} workers):\n")
    print("| workers | wall time |")
    print("|---|---|")
    for w in (10, 100, 1000):
        print(f"| {w:,} | {1e6 * per_flight_core / w / 3600:,.2f} h |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
