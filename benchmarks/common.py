"""What every workload shares: the timer, the result row, machine details, table output."""
from __future__ import annotations

import csv
import datetime as _dt
import gc
import os
import platform
import statistics
import time
from dataclasses import asdict, dataclass, fields
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Sequence

REPEATS = 3
#: the repository root (benchmarks/..): diagrams are found from here wherever the command runs
ROOT = Path(__file__).resolve().parent.parent
QUAD_FL = ROOT / "diagrams" / "quad_fl.yaml"


def cpu_time(run: Callable[[], Any], repeats: int = REPEATS) -> tuple[float, Any]:
    """Median CPU seconds (time.process_time) of `repeats` calls of `run`, and the last result.

    `run` must do the whole measured thing from the initial state (reset included) each time.
    """
    times, result = [], None
    for _ in range(repeats):
        gc.collect()
        t0 = time.process_time()
        result = run()
        times.append(time.process_time() - t0)
    return statistics.median(times), result


def wall_time(run: Callable[[], Any], repeats: int = REPEATS) -> tuple[float, Any]:
    """Median wall seconds (time.perf_counter) of `repeats` calls of `run`."""
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


@dataclass
class Row:
    """One measured system of one workload. Times are per simulation step and instance."""

    workload: str
    system: str
    instances: int = 1
    steps: int | None = None              # steps timed per repeat
    cpu_s_per_step: float | None = None   # median CPU time / (instances * steps) [s]
    wall_s: float | None = None           # median wall time of a whole command [s]
    cpu_s: float | None = None            # median CPU time of a whole command, or a part of one [s]
    vs_numba: float | None = None         # cpu_s_per_step / the hand-written numba baseline's
    vs_python: float | None = None        # cpu_s_per_step / the straight-line Python baseline's
    vs_numpy: float | None = None         # cpu_s_per_step / the hand-written batched numpy's (same N)
    x_real_time: float | None = None      # simulated seconds per CPU second (per instance)
    error: float | None = None            # accuracy check, see error_what
    error_what: str = ""
    note: str = ""


def missing(workload: str, system: str, why: str) -> Row:
    return Row(workload, system, note=f"not measured: {why}")


def ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0 else a / b


def per_step(rows: Sequence[Row], system: str, instances: int | None = None) -> float | None:
    """CPU time per step of the row named `system` (and with `instances`, if given)."""
    for r in rows:
        if r.system == system and (instances is None or r.instances == instances):
            return r.cpu_s_per_step
    return None


# -- machine details ---------------------------------------------------------------------------------


def version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict[str, str]:
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu": _cpu_model(),
        "cores": str(os.cpu_count()),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "blockrun": version("blockrun"),
        "numpy": version("numpy"),
        "numba": version("numba"),
        "bdsim": version("bdsim"),
        "pathsim": version("pathsim"),
        "scipy": version("scipy"),
    }


# -- output -------------------------------------------------------------------------------------------


def _num(v: float | None, digits: int = 3) -> str:
    if v is None:
        return ""
    if v == 0:
        return "0"
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    if abs(v) < 1e-2:
        return f"{v:.2e}"
    return f"{v:.{digits}g}"


def us(v: float | None) -> str:
    """Seconds as microseconds: 3 significant digits, whole numbers from 1000 up."""
    if v is None:
        return ""
    v *= 1e6
    return f"{v:,.0f}" if v >= 1000 else f"{v:.3g}"


def times(v: float | None) -> str:
    """A ratio: 1.57x, 25.5x, 3,510x."""
    if v is None:
        return ""
    return f"{v:,.0f}x" if v >= 100 else f"{v:.3g}x"


#: Markdown columns: header -> function of a Row
COLUMNS: dict[str, Callable[[Row], str]] = {
    "system": lambda r: r.system,
    "N": lambda r: f"{r.instances:,}",
    "steps": lambda r: "" if r.steps is None else f"{r.steps:,}",
    "CPU us/step": lambda r: us(r.cpu_s_per_step),
    "wall s": lambda r: "" if r.wall_s is None else f"{r.wall_s:.3f}",
    "CPU s": lambda r: "" if r.cpu_s is None else f"{r.cpu_s:.3f}",
    "vs numba": lambda r: times(r.vs_numba),
    "vs Python": lambda r: times(r.vs_python),
    "vs numpy": lambda r: times(r.vs_numpy),
    "x real time": lambda r: _num(r.x_real_time),
    "error": lambda r: "" if r.error is None else f"{r.error:.1e} ({r.error_what})",
    "note": lambda r: r.note,
}


def markdown_table(rows: Sequence[Row], columns: Sequence[str]) -> str:
    head = "| " + " | ".join(columns) + " |"
    rule = "|" + "|".join("---" for _ in columns) + "|"
    body = ["| " + " | ".join(COLUMNS[c](r) for c in columns) + " |" for r in rows]
    return "\n".join([head, rule, *body])


def write_csv(rows: Sequence[Row], path: Path, info: dict[str, str]) -> None:
    """One line per row: the Row's fields (floats at full precision, empty when not
    applicable), then the machine details, repeated on every line so each stands alone."""
    names = [f.name for f in fields(Row)] + list(info)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=names)
        w.writeheader()
        for r in rows:
            values = {k: ("" if v is None else (repr(v) if isinstance(v, float) else v))
                      for k, v in asdict(r).items()}
            w.writerow({**values, **info})
