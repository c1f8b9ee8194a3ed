"""Workload 4: whole commands (#14 item 1), CPU seconds of fresh `blockrun` processes, side by
side with the hand-written loop that writes the same signals.csv.

- start-up: ``blockrun diagrams/quad_fl.yaml --t-end 0.001 --out <tmp>`` (import, load,
  compile, code generation, one step, signals.csv and run.json), with the compile cache warm
  (the second run of an unchanged diagram: what a user sees from then on) and switched off
  (``BLOCKRUN_COMPILE_CACHE=0``: a first run, or a changed diagram);
- the whole default command ``blockrun diagrams/quad_fl.yaml --out <tmp>`` (the 25 s flight; the
  default backend, auto: C where a C compiler is found, its library cached, else fused);
- stepping + recording = CPU(whole command) - CPU(start-up command), against
  `quad_baseline.run_python_csv` (plain Python floats, the same 22 columns written with repr);
- the same with ``--backend fused`` (the default before auto) and ``--backend numba``, its disk
  cache warm.

CPU time of a child is its user + system time (``resource.getrusage(RUSAGE_CHILDREN)``), the
least of 5 runs (1 with --quick) after one untimed run that warms the caches: on a shared
machine a run is only ever slowed by others, and a difference of two commands (stepping +
recording) is otherwise mostly their noise. The two commands of a difference run in turn,
round after round, so that a drift of the machine's speed hits both alike. Children run as an
installed blockrun does, writing and reading .pyc files (PYTHONDONTWRITEBYTECODE unset), with
the default backend (BLOCKRUN_BACKEND unset).
"""
from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from . import quad_baseline as qb
from .common import QUAD_FL, ROOT, Row, cpu_time, ratio

WORKLOAD = "startup"
TITLE = "4. Whole commands (fresh processes, CPU seconds)"
ABOUT = ("CPU seconds (user + system) of `blockrun` commands run as fresh processes on diagrams/quad_fl.yaml "
         "(the 25 s flight, 25,000 RK4 steps, 22 CSV columns), the least of 5 runs after a warm-up run "
         "(the commands of a difference in turn, round after round); "
         "`vs Python` compares stepping + recording (whole command - start-up command) with the "
         "hand-written Python loop that writes the same signals.csv; `x real time` is 25 s / CPU s.")
COLUMNS = ["system", "CPU s", "vs Python", "x real time", "note"]

FLIGHT_S = 25.0
STEPS = 25_000


def _blockrun_command() -> list[str]:
    """The `blockrun` console script of this interpreter's environment."""
    script = Path(sys.executable).with_name("blockrun")
    if script.exists():
        return [str(script)]
    found = shutil.which("blockrun")
    if found:
        return [found]
    return [sys.executable, "-c", "import sys; from blockrun.engine.app.cli import main; sys.exit(main())"]


def child_cpu(argv: list[str], repeats: int, env: dict[str, str] | None = None) -> float:
    """The least CPU seconds of `repeats` runs of `argv` as a child process, after one warm-up run."""
    return in_turn([(argv, None)], repeats, env)[0][0]


def in_turn(commands: list[tuple[list[str], Path | None]], repeats: int,
            env: dict[str, str] | None = None) -> list[tuple[float, float]]:
    """For each (argv, its run.json or None) of `commands`: the least CPU seconds of `repeats`
    runs as a child process, and the least CPU seconds of the run itself as its run.json says
    (`cpu_time_s`: stepping, recording and writing the streamed signals, measured inside the
    process; NaN without). The commands run in turn, one round after another, after a warm-up
    round, so that a drift in the machine's speed hits them alike."""
    env = {k: v for k, v in (env or os.environ).items() if k not in ("PYTHONDONTWRITEBYTECODE", "BLOCKRUN_BACKEND")}
    times: list[list[float]] = [[] for _ in commands]
    inside: list[list[float]] = [[] for _ in commands]
    for i in range(repeats + 1):
        for j, (argv, run_json) in enumerate(commands):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            done = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            if done.returncode != 0:
                raise RuntimeError(f"{' '.join(argv)} exited with {done.returncode}:\n{done.stderr}")
            if i:
                times[j].append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
                if run_json is not None:
                    inside[j].append(json.loads(run_json.read_text())["cpu_time_s"])
    return [(min(t), min(ins) if ins else float("nan")) for t, ins in zip(times, inside)]


def _numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def run(quick: bool) -> list[Row]:
    repeats = 1 if quick else 5
    exe = [*_blockrun_command(), str(QUAD_FL.relative_to(ROOT))]
    rows: list[Row] = []
    with tempfile.TemporaryDirectory(prefix="blockrun-bench-") as tmp:
        out = ["--out", str(Path(tmp) / "out"), "--quiet"]
        floor = child_cpu([sys.executable, "-c", "import numpy"], repeats)
        rows.append(Row(WORKLOAD, "python -c 'import numpy'", cpu_s=floor, note="the floor: Python and numpy"))
        no_cache = dict(os.environ, BLOCKRUN_COMPILE_CACHE="0")
        cold = child_cpu([*exe, "--t-end", "0.001", *out], repeats, no_cache)
        rows.append(Row(WORKLOAD, "start-up, no compile cache", cpu_s=cold,
                        note="--t-end 0.001 with BLOCKRUN_COMPILE_CACHE=0: import, load, compile, code generation"))
        run_json = Path(tmp) / "out" / "run.json"
        (start, _), (whole, inside) = in_turn([([*exe, "--t-end", "0.001", *out], None), ([*exe, *out], run_json)],
                                              repeats)
        rows.append(Row(WORKLOAD, "start-up (--t-end 0.001)", cpu_s=start,
                        note="compile cache warm: import, the cached plan and code, 1 step, signals.csv, run.json"))
        hand, _ = cpu_time(lambda: qb.run_python_csv(STEPS, Path(tmp) / "hand.csv"), repeats)
        rows.append(Row(WORKLOAD, "blockrun diagrams/quad_fl.yaml", cpu_s=whole, x_real_time=ratio(FLIGHT_S, whole),
                        note="the whole default command (backend auto: C with a compiler, signals.csv)"))
        rows.append(Row(WORKLOAD, "  stepping + recording", cpu_s=whole - start, vs_python=ratio(whole - start, hand),
                        x_real_time=ratio(FLIGHT_S, whole - start), note="whole command - start-up command"))
        rows.append(Row(WORKLOAD, "  stepping + recording, in process", cpu_s=inside, vs_python=ratio(inside, hand),
                        x_real_time=ratio(FLIGHT_S, inside), note="run.json cpu_time_s of the whole command"))
        (fu_start, _), (fu_whole, _) = in_turn([([*exe, "--backend", "fused", "--t-end", "0.001", *out], None),
                                                ([*exe, "--backend", "fused", *out], None)], repeats)
        rows.append(Row(WORKLOAD, "start-up, --backend fused", cpu_s=fu_start, note="--t-end 0.001, compile cache warm"))
        rows.append(Row(WORKLOAD, "blockrun ... --backend fused", cpu_s=fu_whole, x_real_time=ratio(FLIGHT_S, fu_whole),
                        note="the whole command on generated Python (the default before auto)"))
        rows.append(Row(WORKLOAD, "  stepping + recording (fused)", cpu_s=fu_whole - fu_start,
                        vs_python=ratio(fu_whole - fu_start, hand), x_real_time=ratio(FLIGHT_S, fu_whole - fu_start),
                        note="whole command - start-up command"))
        rows.append(Row(WORKLOAD, "hand-written Python loop + CSV", cpu_s=hand, vs_python=1.0,
                        x_real_time=ratio(FLIGHT_S, hand), note="quad_baseline.run_python_csv, in process"))
        if _numba_available():
            numba = [*exe, "--backend", "numba"]
            (nb_start, _), (nb_whole, nb_inside), (nb_npz, nb_npz_inside) = in_turn(
                [([*numba, "--t-end", "0.001", *out], None), ([*numba, *out], run_json),
                 ([*numba, "--format", "npz", *out], run_json)], repeats)
            rows.append(Row(WORKLOAD, "start-up, --backend numba", cpu_s=nb_start,
                            note="--t-end 0.001, numba's cache warm (importing numba is most of it)"))
            rows.append(Row(WORKLOAD, "blockrun ... --backend numba", cpu_s=nb_whole,
                            x_real_time=ratio(FLIGHT_S, nb_whole), note="the whole command, numba's cache warm"))
            rows.append(Row(WORKLOAD, "  stepping + recording (numba)", cpu_s=nb_whole - nb_start,
                            vs_python=ratio(nb_whole - nb_start, hand), x_real_time=ratio(FLIGHT_S, nb_whole - nb_start),
                            note="whole command - start-up command"))
            rows.append(Row(WORKLOAD, "  stepping + recording (numba), in process", cpu_s=nb_inside,
                            vs_python=ratio(nb_inside, hand), x_real_time=ratio(FLIGHT_S, nb_inside),
                            note="run.json cpu_time_s of the whole command"))
            rows.append(Row(WORKLOAD, "  stepping + recording (numba, npz)", cpu_s=nb_npz - nb_start,
                            x_real_time=ratio(FLIGHT_S, nb_npz - nb_start),
                            note="--format npz: whole command - start-up command"))
            rows.append(Row(WORKLOAD, "  stepping + recording (numba, npz), in process", cpu_s=nb_npz_inside,
                            x_real_time=ratio(FLIGHT_S, nb_npz_inside),
                            note="run.json cpu_time_s (signals.npz is written after it)"))
        rows += _writer_rows(hand)
    return rows


def _writer_rows(hand: float) -> list[Row]:
    """signals.csv's writer alone on a table of quad_fl's size: the C one a run uses where a
    compiler is found, the Python one otherwise, and a repr call per value (before #14)."""
    from blockrun.engine.backends import csvtext
    from blockrun.engine.output.writers import csv_lines

    rng = np.random.default_rng(14)
    table = rng.standard_normal((STEPS + 1, 22)) * 10.0 ** rng.integers(-6, 4, size=(STEPS + 1, 22))
    per_value, _ = cpu_time(lambda: "".join(",".join(map(repr, map(float, row))) + "\n" for row in table))
    whole, _ = cpu_time(lambda: csv_lines(table))
    rows = []
    if csvtext.formatter() is csvtext.csv_lines:
        native, _ = cpu_time(lambda: csvtext.csv_lines(table))
        rows.append(Row(WORKLOAD, "CSV writer: C", cpu_s=native,
                        note="the same text in C (engine/backends/csvtext.py; what a run uses with a compiler)"))
    return rows + [Row(WORKLOAD, "CSV writer: csv_lines", cpu_s=whole,
                       note="25,001 x 22 doubles to text in Python (engine/output/writers.py; without a compiler)"),
                   Row(WORKLOAD, "CSV writer: repr per value", cpu_s=per_value,
                       note="the same text, one repr call per value (before)")]


def _cpu(rows: list[Row], system: str) -> float | None:
    return next((r.cpu_s for r in rows if r.system == system), None)


def _target(text: str, value: float | None, shown: str, ok) -> tuple[str, str, bool | None]:
    return (text, "" if value is None else shown.format(value), None if value is None else ok(value))


def targets(rows: list[Row]) -> list[tuple[str, str, bool | None]]:
    start = _cpu(rows, "start-up (--t-end 0.001)")
    step = next((r.vs_python for r in rows if r.system == "  stepping + recording"), None)
    whole = next((r.x_real_time for r in rows if r.system == "  stepping + recording"), None)
    numba = next((r.x_real_time for r in rows if r.system == "  stepping + recording (numba)"), None)
    numba_npz = next((r.x_real_time for r in rows if r.system == "  stepping + recording (numba, npz)"), None)
    inside = next((r.x_real_time for r in rows if r.system == "  stepping + recording, in process"), None)
    numba_inside = next((r.x_real_time for r in rows if r.system == "  stepping + recording (numba), in process"), None)
    return [_target("start-up + load + compile of quad_fl < 0.25 s CPU", start, "{:.3f} s", lambda v: v < 0.25),
            _target("stepping + recording <= 1.0x the hand loop writing the same CSV", step, "{:.2f}x",
                    lambda v: v <= 1.0),
            _target("whole default command >= 40x real time (whole - start-up)", whole, "{:.3g}x",
                    lambda v: v >= 40),
            _target("  the same measured inside the process (run.json cpu_time_s)", inside, "{:.3g}x",
                    lambda v: v >= 40),
            _target("whole command with --backend numba (cache warm) >= 500x real time (whole - start-up)", numba,
                    "{:.3g}x", lambda v: v >= 500),
            _target("  the same measured inside the process (run.json cpu_time_s)", numba_inside, "{:.3g}x",
                    lambda v: v >= 500),
            _target("the same with --format npz (the writer no longer the bottleneck)", numba_npz, "{:.3g}x",
                    lambda v: v >= 500)]
