"""Solver accuracy: the mass-spring analytic solution and measured convergence orders."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import Simulation, compile, load

MASS_SPRING = Path(__file__).resolve().parents[2] / "diagrams" / "mass_spring.yaml"


def analytic(t, w=2.0, zeta=0.1):
    wd = w * np.sqrt(1 - zeta**2)
    return np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t))


def final_error(solver: str, dt: float, t_end: float = 2.0) -> float:
    plan = compile(load(MASS_SPRING), solver=solver, dt=dt, t_end=t_end)
    rec = Simulation(plan).run()
    assert rec.time[-1] == pytest.approx(t_end)
    return abs(rec["x"][-1] - analytic(t_end))


def test_mass_spring_matches_analytic_solution_with_rk4():
    plan = compile(load(MASS_SPRING))
    assert plan.solver.name == "rk4" and plan.dt == 1e-3 and plan.n_steps == 10_000
    rec = Simulation(plan).run()
    err = np.abs(rec["x"] - analytic(rec.time)).max()
    assert err < 1e-8
    # the velocity too: v = dx/dt
    w, z = 2.0, 0.1
    wd = w * np.sqrt(1 - z**2)
    v = -np.exp(-z * w * rec.time) * (w**2 / wd) * np.sin(wd * rec.time)
    assert np.abs(rec["v"] - v).max() < 1e-8


@pytest.mark.parametrize("solver, order", [("euler", 1), ("heun", 2), ("rk4", 4)])
def test_convergence_order_from_error_slopes(solver, order):
    dts = [0.02, 0.01, 0.005, 0.0025]
    errs = [final_error(solver, dt) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope == pytest.approx(order, abs=0.15), (solver, errs)


def test_step_source_keeps_rk4_order(run_text):
    """A Step inside the run is seen at step boundaries only, so RK4 keeps order 4."""
    text = """
    blockrun: 1
    simulation: {t_end: 2.0, solver: rk4}
    blocks:
      s:  {type: Step, time: 0.5, before: 0.0, after: 1.0}
      d:  {type: Sum, signs: "+-", inputs: [s, y]}
      y:  {type: Integrator, initial: 0.0, inputs: [d]}
    record: {y: y}
    """
    # exact: y = 1 - exp(-(t - 0.5)) for t >= 0.5
    errs = []
    dts = [0.05, 0.025, 0.0125]
    for dt in dts:
        _, rec = run_text(text, dt=dt)
        errs.append(abs(rec["y"][-1] - (1 - np.exp(-1.5))))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope == pytest.approx(4, abs=0.3)
