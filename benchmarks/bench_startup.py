"""Workload 4: start-up, the wall time of two `blockrun` commands as fresh processes.

`blockrun validate diagrams/quad_fl.yaml` (import, load, elaborate, compile) and a first run
of 100 steps, `blockrun diagrams/quad_fl.yaml --t-end 0.1 --out <tmp>` (the same, plus code
generation, the run and writing signals.csv and run.json). Median of 3, wall clock.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .common import QUAD_FL, ROOT, Row, wall_time

WORKLOAD = "startup"
TITLE = "4. Start-up (fresh processes, wall time)"
ABOUT = "Wall time of the whole command as a subprocess, median of 3 runs."
COLUMNS = ["system", "wall s", "note"]


def _blockrun_command() -> list[str]:
    """The `blockrun` console script of this interpreter's environment."""
    script = Path(sys.executable).with_name("blockrun")
    if script.exists():
        return [str(script)]
    found = shutil.which("blockrun")
    if found:
        return [found]
    return [sys.executable, "-c", "import sys; from blockrun.engine.app.cli import main; sys.exit(main())"]


def _timed(argv: list[str]) -> float:
    def once():
        done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(argv)} exited with {done.returncode}:\n{done.stderr}")
    wall, _ = wall_time(once)
    return wall


def run(quick: bool) -> list[Row]:
    exe = _blockrun_command()
    diagram = str(QUAD_FL.relative_to(ROOT))
    rows = [Row(WORKLOAD, "blockrun validate diagrams/quad_fl.yaml", wall_s=_timed([*exe, "validate", diagram]),
                note="import, load, elaborate, compile")]
    with tempfile.TemporaryDirectory(prefix="blockrun-bench-") as out:
        wall = _timed([*exe, diagram, "--t-end", "0.1", "--out", out])
    rows.append(Row(WORKLOAD, "blockrun diagrams/quad_fl.yaml --t-end 0.1", wall_s=wall,
                    note="100 steps: the above, code generation, run, signals.csv and run.json"))
    return rows


def targets(rows: list[Row]) -> list[tuple[str, str, bool | None]]:
    return []
