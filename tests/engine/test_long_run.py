"""A one-hour simulated flight of quad_fl.yaml runs in bounded memory: signals.csv is written
while the run goes, so peak memory does not grow with the number of steps."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

_PEAK = """
import resource, sys
from blockrun.engine.cli import main
code = main(sys.argv[1:])
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)  # kB on Linux
sys.exit(code)
"""


def _peak_kb(tmp: Path, t_end: str) -> tuple[int, int]:
    out = tmp / t_end
    cmd = [sys.executable, "-c", _PEAK, "run", str(ROOT / "diagrams" / "quad_fl.yaml"), "--t-end", t_end,
           "--record-every", "10", "--out", str(out), "--quiet"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    rows = sum(1 for _ in (out / "signals.csv").open()) - 1
    return int(done.stdout.strip().splitlines()[-1]), rows


def test_one_hour_flight_runs_in_bounded_memory(tmp_path):
    short_kb, short_rows = _peak_kb(tmp_path, "60")
    long_kb, long_rows = _peak_kb(tmp_path, "3600")
    assert short_rows == 6001 and long_rows == 360001
    # 360,000 rows of 22 numbers would be 63 MB in memory; streamed, the peak stays put
    assert long_kb - short_kb < 20_000, (short_kb, long_kb)
