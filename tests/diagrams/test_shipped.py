"""Every shipped diagram runs from the CLI, and each example checks out against theory."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from blockrun.engine import Simulation, compile, load
from blockrun.engine.app.cli import main

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"
SHIPPED = sorted(DIAGRAMS.glob("*.yaml"))


def test_there_are_shipped_diagrams():
    assert {p.name for p in SHIPPED} >= {"mass_spring.yaml", "pid_first_order.yaml", "sampled_pi.yaml"}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_diagram_runs_from_the_cli(path, tmp_path, capsys):
    assert main(["run", str(path), "--out", str(tmp_path), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    lines = (tmp_path / "signals.csv").read_text().splitlines()
    d = load(path)
    assert lines[0].split(",")[0] == "time" and len(lines) > 10
    assert (tmp_path / "run.json").exists()
    assert d.source_text.startswith("# yaml-language-server: $schema=../docs/diagram.schema.json")


def test_pid_loop_matches_the_closed_loop_transfer_function():
    d = load(DIAGRAMS / "pid_first_order.yaml")
    rec = Simulation(compile(d)).run()
    K, tau, Kp, Ki, Kd, N, t0 = 2.0, 0.5, 1.2, 2.0, 0.05, 50.0, 0.5
    # C(s) = Kp + Ki/s + Kd N s/(s+N) = [Kp s(s+N) + Ki (s+N) + Kd N s^2] / [s (s+N)]
    c_num = np.polyadd(np.polyadd(Kp * np.array([1, N, 0]), Ki * np.array([1, N])), Kd * N * np.array([1, 0, 0]))
    c_den = np.array([1, N, 0])
    l_num = K * c_num
    l_den = np.polymul(c_den, [tau, 1])
    t_num, t_den = l_num, np.polyadd(l_den, l_num)
    t = rec.time
    k0 = int(round(t0 / 1e-3))
    _, y_after = signal.step((t_num, t_den), T=t[k0:] - t[k0])
    y_ref = np.concatenate([np.zeros(k0), y_after])
    assert np.abs(rec["y"] - y_ref).max() < 1e-6
    assert rec["y"][-1] == pytest.approx(1.0, abs=1e-3)  # integral action: no steady-state error


def test_sampled_pi_matches_the_exact_discretization():
    d = load(DIAGRAMS / "sampled_pi.yaml")
    rec = Simulation(compile(d)).run()
    K, tau, Ts, Kp, Ki = 1.0, 0.8, 0.05, 1.5, 3.0
    a = np.exp(-Ts / tau)
    y, acc, ys = 0.0, 0.0, []
    for _ in range(int(round(4.0 / Ts)) + 1):
        ys.append(y)
        e = 1.0 - y
        u = Kp * e + acc
        acc += Ki * Ts * e
        y = a * y + (1 - a) * K * u
    samples = rec["y"][::50]
    assert np.abs(samples - np.array(ys)).max() < 1e-9
    # u holds between samples
    u = rec["u"]
    assert np.all(u[1:50] == u[0]) and u[50] != u[0]
