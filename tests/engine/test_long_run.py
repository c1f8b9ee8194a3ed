"""A long simulated flight of quad_fl.yaml runs in bounded memory: signals.csv is written
while the run goes, so peak memory does not grow with the number of steps or rows."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# One child process runs `blockrun run` twice through the in-process main() (a short flight,
# then a long one) and prints its peak resident memory after each: the growth is what the
# long flight's extra rows and steps cost, with imports, compile and buffers already counted.
_PEAKS = """
import resource, sys
from blockrun.engine.app.cli import main
diagram, out = sys.argv[1:3]
for t_end in sys.argv[3:]:
    code = main(["run", diagram, "--t-end", t_end, "--out", out + "/" + t_end, "--quiet"])
    if code:
        sys.exit(code)
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)  # kB on Linux
"""


def test_a_long_flight_runs_in_bounded_memory(tmp_path):
    """240,001 rows of 22 numbers (every step of 4 simulated minutes) would hold 42 MB in
    memory; streamed, the peak grows by less than 20 MB over a flight one tenth as long.
    (It was one hour recorded every 10th step: 360,001 rows, 15 times the steps; a leak of
    more than ~80 bytes a step still shows here.)"""
    cmd = [sys.executable, "-c", _PEAKS, str(ROOT / "diagrams" / "quad_fl.yaml"), str(tmp_path), "24", "240"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    short_kb, long_kb = map(int, done.stdout.split())
    rows = {t: sum(1 for _ in (tmp_path / t / "signals.csv").open()) - 1 for t in ("24", "240")}
    assert rows == {"24": 24001, "240": 240001}
    assert long_kb - short_kb < 20_000, (short_kb, long_kb)
