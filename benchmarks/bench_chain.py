"""Workload 1: the 100-block chain (benchmarks/chain.py), x' = -x, 10,000 RK4 steps of 1e-3 s.

Systems: blockrun (interpreted and fused), the straight-line Python baseline of chain.py, a
hand-written numba baseline, bdsim and PathSim built from their own Gain/Sum/Integrator
blocks, all with classic RK4 at a fixed step. Every system's final x is checked against
the exact exp(-t), so that nobody is timed computing something else.
"""
from __future__ import annotations

import math
from typing import Any, Callable

from .chain import PAIRS, chain_yaml, straight_line_source
from .common import Row, cpu_time, missing, per_step, ratio, version

WORKLOAD = "chain"
TITLE = "1. The 100-block chain (x' = -x, RK4, dt = 1e-3)"
ABOUT = ("50 (Gain, Sum) pairs between an integrator's output and its input. CPU time per RK4 "
         "step (median of 3 runs); slow systems run fewer steps. `error` is |x(t) - exp(-t)| at "
         "the end of a run to t = 10 s (in --quick mode, to the end of the timed run).")
COLUMNS = ["system", "steps", "CPU us/step", "vs numba", "vs Python", "error", "note"]

DT = 1e-3
T_END = 10.0
FULL = int(round(T_END / DT))

#: make(steps) -> run() -> (final x, final t, steps taken)
Maker = Callable[[int], Callable[[], tuple[float, float, int]]]


# -- blockrun ------------------------------------------------------------------------------------------


def _blockrun(backend: str, stepping: bool = False) -> Maker:
    from blockrun.engine import FusedSimulation, Simulation, compile, load_text

    plan = compile(load_text(chain_yaml()))
    if backend == "numba":
        from blockrun.engine.backends.numba_backend import NumbaSimulation
        sim = NumbaSimulation(plan)  # compiles (or loads the disk cache) now: not timed
    elif backend == "c":
        from blockrun.engine.backends.c_backend import CSimulation
        sim = CSimulation(plan)  # builds (or loads the cached library) now: not timed
    else:
        sim = (FusedSimulation if backend == "fused" else Simulation)(plan)

    def make(steps: int):
        def run():
            sim.reset()
            if stepping:
                sim.step(steps)
            else:
                sim.run(steps * plan.dt)  # records x at every step, as a run does
            return float(sim.x[0, 0]), sim.t, sim.k
        return run
    return make


# -- hand-written baselines ------------------------------------------------------------------------------


def _straight_line() -> Maker:
    ns: dict[str, Any] = {}
    exec(compile(straight_line_source(), "<chain straight-line>", "exec"), ns)
    run_chain = ns["run"]

    def make(steps: int):
        return lambda: (run_chain(1.0, steps, DT), steps * DT, steps)
    return make


def _numba() -> Maker:
    import numba

    pairs = PAIRS

    @numba.njit
    def f(v):
        for _ in range(pairs - 1):
            g = 2.0 * v
            v = g - v
        g = 2.0 * v
        return -g + v

    @numba.njit
    def run_chain(x, n, h):
        for _ in range(n):
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x

    run_chain(1.0, 1, DT)  # compile now: compile time is not measured

    def make(steps: int):
        return lambda: (run_chain(1.0, steps, DT), steps * DT, steps)
    return make


# -- peers ----------------------------------------------------------------------------------------------------


def _fixed_rk4_solver():
    """Classic RK4 at a fixed step as a scipy `OdeSolver`, for bdsim (whose integrator is
    scipy's solve_ivp, adaptive methods only; it forwards `method` to solve_ivp)."""
    import numpy as np
    from scipy.integrate import DenseOutput, OdeSolver

    class Linear(DenseOutput):
        def __init__(self, t_old, t, y_old, y):
            super().__init__(t_old, t)
            self.y_old, self.y = y_old, y

        def _call_impl(self, t):
            s = (np.asarray(t) - self.t_old) / (self.t - self.t_old)
            return self.y_old[:, None] + np.outer(self.y - self.y_old, s) if np.ndim(t) else \
                self.y_old + s * (self.y - self.y_old)

    class FixedRK4(OdeSolver):
        def __init__(self, fun, t0, y0, t_bound, vectorized=False, first_step=None, **_):
            super().__init__(fun, t0, y0, t_bound, vectorized)
            self.h = float(first_step)
            self.t_start = t0
            self.n_steps = max(1, int(round((t_bound - t0) / self.h)))
            self.k = 0
            self.y_old = None

        def _step_impl(self):
            t, y, h, f = self.t, self.y, self.h, self.fun
            k1 = f(t, y)
            k2 = f(t + 0.5 * h, y + 0.5 * h * k1)
            k3 = f(t + 0.5 * h, y + 0.5 * h * k2)
            k4 = f(t + h, y + h * k3)
            self.y_old = y
            self.y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            self.k += 1
            # time from the step count (no drift), ending exactly at t_bound
            self.t = self.t_bound if self.k >= self.n_steps else self.t_start + self.k * h
            return True, None

        def _dense_output_impl(self):
            return Linear(self.t_old, self.t, self.y_old, self.y)

    return FixedRK4


def _bdsim() -> Maker:
    import bdsim

    solver = _fixed_rk4_solver()
    sim = bdsim.BDSim(animation=False, graphics=False, progress=False, quiet=True, banner=False,
                      sysargs=False, toolboxes=False)
    bd = sim.blockdiagram()
    x = bd.INTEGRATOR(x0=1.0)
    prev = x
    for i in range(1, PAIRS + 1):
        g = bd.GAIN(2.0)
        s = bd.SUM("-+" if i == PAIRS else "+-")
        bd.connect(prev, g)
        bd.connect(g, s[0])
        bd.connect(prev, s[1])
        prev = s
    bd.connect(prev, x)
    bd.compile()

    def make(steps: int):
        def run():
            out = sim.run(bd, steps * DT, solver_args={"method": solver, "first_step": DT, "max_step": DT})
            return float(out.x[-1, 0]), float(out.t[-1]), len(out.t) - 1
        return run
    return make


def _pathsim() -> Maker:
    from pathsim import Connection, Simulation
    from pathsim.blocks import Adder, Amplifier, Integrator
    from pathsim.solvers import RK4

    x = Integrator(1.0)
    blocks, conns, prev = [x], [], x
    for i in range(1, PAIRS + 1):
        g, s = Amplifier(2.0), Adder("-+" if i == PAIRS else "+-")
        blocks += [g, s]
        conns += [Connection(prev, g, s[1]), Connection(g, s[0])]
        prev = s
    conns.append(Connection(prev, x))
    sim = Simulation(blocks, conns, dt=DT, Solver=RK4, log=False)

    def make(steps: int):
        def run():
            stats = sim.run(steps * DT, reset=True)
            return float(x.outputs[0]), float(sim.time), int(stats["total_steps"])
        return run
    return make


# -- the workload ------------------------------------------------------------------------------------------


def _measure(system: str, build: Callable[[], Maker], steps: int, check_steps: int, note: str = "") -> Row:
    try:
        make = build()
    except ImportError as exc:
        return missing(WORKLOAD, system, f"{exc.name or exc} is not installed")
    cpu, (x, t, done) = cpu_time(make(steps))
    per_step = cpu / done
    if check_steps != steps:
        x, t, _ = make(check_steps)()
    return Row(WORKLOAD, system, steps=done, cpu_s_per_step=per_step, error=abs(x - math.exp(-t)),
               error_what=f"t = {t:g} s", note=note)


def run(quick: bool) -> list[Row]:
    fast, slow = (1_000, 100) if quick else (FULL, 1_000)
    check = (lambda steps: steps) if quick else (lambda steps: FULL)
    specs = [
        ("blockrun interpreted", lambda: _blockrun("interpreted"), slow, "Simulation.run"),
        ("blockrun fused", lambda: _blockrun("fused"), fast, "FusedSimulation.run (records x)"),
        ("blockrun fused, step()", lambda: _blockrun("fused", stepping=True), fast, "no recording"),
        ("blockrun numba", lambda: _blockrun("numba"), fast, "NumbaSimulation.run; compile time excluded"),
        ("blockrun c", lambda: _blockrun("c"), fast, "CSimulation.run; C build time excluded"),
        ("straight-line Python", _straight_line, fast, "chain.straight_line_source()"),
        ("numba (hand-written)", _numba, fast, "@njit RK4 loop; compile time excluded"),
        ("bdsim", _bdsim, slow, f"bdsim {version('bdsim')}: GAIN/SUM/INTEGRATOR, a fixed-step RK4 OdeSolver"),
        ("PathSim", _pathsim, slow, f"PathSim {version('pathsim')}: Amplifier/Adder/Integrator, solvers.RK4"),
    ]
    rows = [_measure(name, build, steps, check(steps), note) for name, build, steps, note in specs]
    numba = per_step(rows, "numba (hand-written)")
    python = per_step(rows, "straight-line Python")
    for r in rows:
        r.vs_numba = ratio(r.cpu_s_per_step, numba)
        r.vs_python = ratio(r.cpu_s_per_step, python)
    return rows


def targets(rows: list[Row]) -> list[tuple[str, str, bool | None]]:
    fused, python = per_step(rows, "blockrun fused"), per_step(rows, "straight-line Python")
    bd, ps = per_step(rows, "bdsim"), per_step(rows, "PathSim")
    out = []
    r = ratio(fused, python)
    out.append(("chain: fused <= 1.5x the straight-line Python baseline",
                "" if r is None else f"{r:.2f}x", None if r is None else r <= 1.5))
    r = ratio(bd, fused)
    out.append(("chain: fused >= 300x faster than bdsim per step",
                "" if r is None else f"{r:.0f}x faster", None if r is None else r >= 300))
    r = ratio(ps, fused)
    out.append(("chain: fused >= 100x faster than PathSim per step",
                "" if r is None else f"{r:.0f}x faster", None if r is None else r >= 100))
    return out
