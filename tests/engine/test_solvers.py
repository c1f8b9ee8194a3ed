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


# -- the stage program: solvers.py is the one place that knows the solvers ----------------------------


def test_the_stage_program_is_the_tableau_with_the_step_multiplied_out():
    from blockrun.engine.model.solvers import SOLVERS
    h = 0.1
    prog = SOLVERS["rk4"].program(h)
    assert [s.offset for s in prog.stages] == [0.5 * h, 0.5 * h, 1.0 * h]
    assert [s.terms for s in prog.stages] == [((0, h * 0.5),), ((1, h * 0.5),), ((2, h * 1.0),)]  # zeros left out
    assert prog.end == ((0, h * (1 / 6)), (1, h * (1 / 3)), (2, h * (1 / 3)), (3, h * (1 / 6)))
    assert SOLVERS["euler"].program(h).stages == () and SOLVERS["euler"].program(h).end == ((0, h),)


def test_a_new_tableau_runs_the_same_on_the_interpreter_and_in_generated_code():
    """Both backends execute the tableau's one stage program: a solver they were never written
    for (Ralston's third-order method) gives the same bits on both, at its own accuracy."""
    import dataclasses

    from blockrun.engine.backends.fused import FusedSimulation
    from blockrun.engine.model.solvers import Tableau
    ralston = Tableau("ralston3", (0.0, 0.5, 0.75), ((), (0.5,), (0.0, 0.75)), (2 / 9, 1 / 3, 4 / 9), 3)
    plan = dataclasses.replace(compile(load(MASS_SPRING), dt=0.01, t_end=2.0), solver=ralston)
    a, b = Simulation(plan).run(), FusedSimulation(plan).run()
    np.testing.assert_array_equal(a.table(), b.table())
    err3 = abs(a["x"][-1] - analytic(2.0))
    assert err3 < final_error("heun", 0.01) / 10 and err3 > final_error("rk4", 0.01)


def test_solver_names_come_from_solvers_py(capsys):
    from blockrun.engine.app.cli import main
    from blockrun.engine.format.schema import diagram_schema
    from blockrun.engine.model.solvers import SOLVER_NAMES, SOLVERS
    assert SOLVER_NAMES == tuple(SOLVERS) == ("euler", "heun", "rk4")
    assert main(["run", str(MASS_SPRING), "--solver", "rk5"]) == 2
    assert "choose from euler, heun, rk4" in capsys.readouterr().err.replace("'", "")
    assert diagram_schema()["properties"]["simulation"]["properties"]["solver"]["enum"] == list(SOLVER_NAMES)
