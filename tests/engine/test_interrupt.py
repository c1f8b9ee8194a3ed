"""Interrupting ``blockrun run``: SIGINT (Ctrl-C) and SIGTERM stop a long run cleanly.

A real process runs the flagship diagram for an hour of simulated time; after about two
seconds of stepping it gets the signal. It must exit with 130, say so on stderr without a
traceback, and leave what it recorded so far: a readable ``signals.csv`` whose rows are the
consecutive steps from t = 0, and a ``run.json`` with status "interrupted" whose ``t_final``
is the last recorded time.
"""
from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")

ROOT = Path(__file__).resolve().parents[2]
DIAGRAM = ROOT / "diagrams" / "quad_fl.yaml"
DT = 1.0e-3                # the diagram's step (and record step: every step is recorded)
RUNNING_S = 2.0            # how long it steps before the signal
START_TIMEOUT_S = 60.0     # until the output folder appears (the run is about to start)
EXIT_TIMEOUT_S = 60.0


@dataclass
class Interrupted:
    signame: str
    code: int
    stdout: str
    stderr: str
    out: Path


def _child_setup() -> None:  # pragma: no cover - runs in the child
    # a shell that starts jobs in the background ignores SIGINT for them, and Python keeps an
    # ignored SIGINT ignored: give the child the default, so it turns SIGINT into KeyboardInterrupt
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupt_run(signame: str, out: Path, running_s: float = RUNNING_S, extra: tuple = ()) -> Interrupted:
    """Start a long run, let it step for `running_s`, send `signame`, wait for the exit."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONIOENCODING="utf-8")
    argv = [sys.executable, "-m", "blockrun.engine.app.cli", "run", str(DIAGRAM), "--t-end", "3600",
            "--out", str(out), "--backend", "fused", *extra]
    proc = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_child_setup)
    try:
        # after compiling, just before it starts stepping, the CLI creates the private folder it
        # writes into (.NAME.tmp-PID-XXXX beside --out, put in place of --out when the run ends)
        started = time.monotonic()
        while not any(out.parent.glob(f".{out.name}.tmp-{proc.pid}-*")):
            if proc.poll() is not None:
                pytest.fail(f"the run ended before it started (exit {proc.returncode}):\n"
                            f"{proc.stderr.read()}")
            if time.monotonic() - started > START_TIMEOUT_S:
                pytest.fail(f"the run did not start within {START_TIMEOUT_S:g} s")
            time.sleep(0.02)
        time.sleep(running_s)
        assert proc.poll() is None, "the run ended before it was interrupted"
        proc.send_signal(getattr(signal, signame))
        try:
            stdout, stderr = proc.communicate(timeout=EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"no exit within {EXIT_TIMEOUT_S:g} s of {signame}")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return Interrupted(signame, proc.returncode, stdout, stderr, out)


@pytest.fixture(scope="module", params=["SIGINT", "SIGTERM"])
def run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Interrupted:
    return interrupt_run(request.param, tmp_path_factory.mktemp(request.param.lower()) / "out")


def expected_header() -> list[str]:
    """'time' and the diagram's record columns (all scalars in quad_fl.yaml), read from the YAML."""
    record = yaml.safe_load(DIAGRAM.read_text())["record"]
    return ["time", *record]


def read_signals(out: Path) -> tuple[list[str], np.ndarray]:
    with open(out / "signals.csv", newline="") as f:
        header = next(csv.reader(f))
    data = np.loadtxt(out / "signals.csv", delimiter=",", skiprows=1, ndmin=2)
    return header, data


def test_exit_code_and_message(run: Interrupted) -> None:
    assert "Traceback" not in run.stdout + run.stderr, run.stderr
    assert run.code == 130, f"exit code {run.code} after {run.signame}, stderr:\n{run.stderr}"
    assert "interrupted" in run.stderr, run.stderr
    assert run.stdout == "", run.stdout


def test_signals_csv_holds_consecutive_steps_from_zero(run: Interrupted) -> None:
    header, data = read_signals(run.out)
    assert header == expected_header()
    assert data.shape[1] == len(header)
    assert len(data) > 10, "about two seconds of stepping recorded more than a few rows"
    t = data[:, 0]
    k = np.arange(len(t))
    assert np.array_equal(t, k * DT), "rows must be the steps 0, 1, 2, ... with no gap"
    assert np.isfinite(data).all()


def test_run_json_says_interrupted_at_the_last_row(run: Interrupted) -> None:
    info = json.loads((run.out / "run.json").read_text())
    _, data = read_signals(run.out)
    assert info["status"] == "interrupted"
    assert info["t_final"] == data[-1, 0]
    assert info["rows"] == len(data)
    assert info["columns"] == expected_header()
    assert info["t_end"] == 3600.0


def test_report_names_the_signal(run: Interrupted) -> None:
    """The message says which signal stopped the run, on stderr and in run.json."""
    info = json.loads((run.out / "run.json").read_text())
    assert f"interrupted by {run.signame}" in run.stderr, run.stderr
    assert info["message"] == f"interrupted by {run.signame}"


def test_note_gives_the_kept_samples_and_the_last_time(run: Interrupted) -> None:
    """'kept the N samples recorded up to t = T s': N rows, and T the time of the last one."""
    _, data = read_signals(run.out)
    info = json.loads((run.out / "run.json").read_text())
    m = re.search(r"kept the (\d+) samples recorded up to t = (\S+) s", run.stderr)
    assert m, run.stderr
    assert int(m.group(1)) == len(data)
    assert m.group(2) == f"{data[-1, 0]:.9g}", \
        f"the note says t = {m.group(2)} s, the last recorded row is t = {data[-1, 0]:.9g} s"
    # the steps taken: the rows recorded at t_0 .. t_(k-1), or one more if the signal came after
    # a row was recorded and before its step was counted
    assert info["steps"] in (len(data) - 1, len(data)), \
        f"{info['steps']} steps were taken but only {len(data)} rows were kept"


@pytest.mark.parametrize("signame, moments", [("SIGINT", (0.3, 0.8)), ("SIGTERM", (0.55, 1.05))],
                         ids=["SIGINT", "SIGTERM"])
def test_interrupt_at_any_moment_keeps_a_consistent_recording(signame: str, moments: tuple, tmp_path: Path) -> None:
    """The signal can arrive anywhere in a step (also while a row is being recorded):
    each of several interrupts at different moments must still exit cleanly. The four
    moments are shared out between the two signals (both take the same path to the stop),
    and the module's two runs above add one more moment for each."""
    for i, running in enumerate(moments):
        r = interrupt_run(signame, tmp_path / f"out{i}", running_s=running)
        assert "Traceback" not in r.stderr, f"interrupt {i + 1} (after {running} s):\n{r.stderr}"
        assert r.code == 130, f"interrupt {i + 1}: exit code {r.code}:\n{r.stderr}"
        header, data = read_signals(r.out)
        assert header == expected_header()
        assert np.array_equal(data[:, 0], np.arange(len(data)) * DT)
        steps = json.loads((r.out / "run.json").read_text())["steps"]
        assert steps in (len(data) - 1, len(data)), \
            f"interrupt {i + 1}: {steps} steps were taken but only {len(data)} rows were kept"


def test_interrupting_a_sweep_keeps_the_instances_run_so_far(tmp_path: Path) -> None:
    """A sweep run one by one: the interrupted instance keeps its samples, the rest are 'not run'."""
    r = interrupt_run("SIGINT", tmp_path / "out", extra=("--sweep", "k1_z=1,2,3", "--record-every", "10"))
    assert "Traceback" not in r.stderr and r.code == 130, r.stderr
    assert "0 of 3 instances finished" in r.stderr, r.stderr
    info = json.loads((r.out / "run.json").read_text())
    assert info["status"] == "interrupted" and info["statuses"] == ["interrupted", "not run", "not run"]
    header, data = read_signals(r.out / "instances" / "000")
    assert header == expected_header() and len(data) > 10
    assert np.allclose(data[:, 0], np.arange(len(data)) * 10 * DT, rtol=0, atol=1e-9)
    first = json.loads((r.out / "instances" / "000" / "run.json").read_text())
    assert first["status"] == "interrupted" and first["rows"] == len(data)
    summary = list(csv.reader((r.out / "summary.csv").open(newline="")))
    assert [row[2] for row in summary[1:]] == ["interrupted", "not run", "not run"]
    assert all(len(row) == len(summary[0]) for row in summary), "every row has every column"
    assert summary[2][3:] == [""] * (len(summary[0]) - 3), "the values an instance did not compute are empty"
