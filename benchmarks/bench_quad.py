"""Workload 2: the flagship diagrams/quad_fl.yaml, 25 s of flight at dt = 1e-3 (25,000 RK4 steps).

Systems: blockrun interpreted (fewer steps), blockrun fused, and the hand-written baselines of
benchmarks/quad_baseline.py (plain Python floats, and the same code compiled with numba).
The baselines' z(t) and psi(t) are checked against blockrun's fused run over the first 10 s
(the interpreter over its own, shorter run).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from . import quad_baseline as qb
from .common import QUAD_FL, Row, cpu_time, missing, per_step, ratio

WORKLOAD = "quad_fl"
TITLE = "2. quad_fl.yaml (the flagship closed loop, RK4, dt = 1e-3)"
ABOUT = ("The quadcopter, its four motors and the feedback-linearization controller "
         "(18 continuous states), flying the diagram's 25 s stick script. CPU time per step "
         "(median of 3 runs); `x real time` is simulated seconds per CPU second. `error` is "
         "max(|dz|, |dpsi|) [m, rad] against blockrun's fused run over the first 10 s "
         "(the interpreter: over its own run; --quick: over the timed run).")
COLUMNS = ["system", "steps", "CPU us/step", "vs numba", "vs Python", "x real time", "error", "note"]

DT = qb.DT
FULL = 25_000
CHECK = 10_000  # the first 10 s


def _blockrun(backend: str):
    from blockrun.engine import FusedSimulation, Simulation, compile, load

    plan = compile(load(QUAD_FL))
    if backend == "numba":
        from blockrun.engine.backends.numba_backend import NumbaSimulation
        return NumbaSimulation(plan)  # compiles (or loads the disk cache) now: not timed
    if backend == "c":
        from blockrun.engine.backends.c_backend import CSimulation
        return CSimulation(plan)  # builds (or loads the cached library) now: not timed
    return (FusedSimulation if backend == "fused" else Simulation)(plan)


def _trace(rec: Any) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(rec["z"], dtype=float), np.asarray(rec["psi"], dtype=float)


def _error(z: Any, psi: Any, ref: tuple[np.ndarray, np.ndarray], n: int) -> float:
    """max(|dz|, |dpsi|) over the first n + 1 samples (t_0 .. t_n)."""
    z, psi = np.asarray(z)[: n + 1], np.asarray(psi)[: n + 1]
    return float(max(np.max(np.abs(z - ref[0][: n + 1])), np.max(np.abs(psi - ref[1][: n + 1]))))


def run(quick: bool) -> list[Row]:
    steps, slow = (500, 100) if quick else (FULL, 1_000)
    check = min(steps, CHECK)
    what = f"to {check * DT:g} s"
    rows: list[Row] = []

    # blockrun fused: the reference trace comes from its own timed run
    fused = _blockrun("fused")

    def run_fused():
        fused.reset()
        return fused.run(steps * DT)
    cpu, rec = cpu_time(run_fused)
    ref = _trace(rec)
    rows.append(Row(WORKLOAD, "blockrun fused", steps=steps, cpu_s_per_step=cpu / steps,
                    note="FusedSimulation.run (records 21 signals); the reference trace for `error`"))

    def step_fused():
        fused.reset()
        fused.step(steps)
        return fused.x
    cpu, _ = cpu_time(step_fused)
    rows.append(Row(WORKLOAD, "blockrun fused, step()", steps=steps, cpu_s_per_step=cpu / steps,
                    note="no recording"))

    def compiled(backend: str, system: str, note: str) -> Row:
        sim = _blockrun(backend)

        def go():
            sim.reset()
            return sim.run(steps * DT)
        cpu, rec_b = cpu_time(go)
        z, psi = _trace(rec_b)
        return Row(WORKLOAD, system, steps=steps, cpu_s_per_step=cpu / steps, error=_error(z, psi, ref, check),
                   error_what=what, note=note)

    try:
        rows.append(compiled("numba", "blockrun numba",
                             "NumbaSimulation.run (records 21 signals); compile time excluded"))
    except ImportError as exc:
        rows.append(missing(WORKLOAD, "blockrun numba", f"{exc.name} is not installed"))
    rows.append(compiled("c", "blockrun c", "CSimulation.run (records 21 signals); C build time excluded"))

    interp = _blockrun("interpreted")

    def run_interp():
        interp.reset()
        return interp.run(slow * DT)
    cpu, rec_i = cpu_time(run_interp)
    z, psi = _trace(rec_i)
    rows.append(Row(WORKLOAD, "blockrun interpreted", steps=slow, cpu_s_per_step=cpu / slow,
                    error=_error(z, psi, ref, slow), error_what=f"to {slow * DT:g} s",
                    note="Simulation.run (records 21 signals)"))

    cpu, _ = cpu_time(lambda: qb.run_python(steps))
    _, (_, z, psi) = qb.run_python(check, record=True)
    rows.append(Row(WORKLOAD, "straight-line Python", steps=steps, cpu_s_per_step=cpu / steps,
                    error=_error(z, psi, ref, check), error_what=what,
                    note="benchmarks/quad_baseline.py run_python"))

    try:
        qb.run_numba(1)  # compile now: compile time is not measured
    except ImportError as exc:
        rows.append(missing(WORKLOAD, "numba (hand-written)", f"{exc.name} is not installed"))
    else:
        cpu, _ = cpu_time(lambda: qb.run_numba(steps))
        _, (_, z, psi) = qb.run_numba(check, record=True)
        rows.append(Row(WORKLOAD, "numba (hand-written)", steps=steps, cpu_s_per_step=cpu / steps,
                        error=_error(z, psi, ref, check), error_what=what,
                        note="the same derivatives under @njit; compile time excluded"))

    numba, python = per_step(rows, "numba (hand-written)"), per_step(rows, "straight-line Python")
    for r in rows:
        r.vs_numba = ratio(r.cpu_s_per_step, numba)
        r.vs_python = ratio(r.cpu_s_per_step, python)
        r.x_real_time = ratio(DT, r.cpu_s_per_step)
    return rows


def targets(rows: list[Row]) -> list[tuple[str, str, bool | None]]:
    fused, python = per_step(rows, "blockrun fused"), per_step(rows, "straight-line Python")
    r = ratio(fused, python)
    rt = ratio(DT, fused)
    return [("quad_fl: fused <= 1.5x the straight-line Python baseline",
             "" if r is None else f"{r:.2f}x", None if r is None else r <= 1.5),
            ("quad_fl: fused >= 10x real time",
             "" if rt is None else f"{rt:.3g}x real time", None if rt is None else rt >= 10)] + _numba_targets(rows)


def _numba_targets(rows: list[Row]) -> list[tuple[str, str, bool | None]]:
    nb, hand = per_step(rows, "blockrun numba"), per_step(rows, "numba (hand-written)")
    r = ratio(nb, hand)
    rt = ratio(DT, nb)
    return [("quad_fl: numba backend <= 2x the hand-written numba baseline",
             "" if r is None else f"{r:.2f}x", None if r is None else r <= 2.0),
            ("quad_fl: numba backend >= 500x real time",
             "" if rt is None else f"{rt:.3g}x real time", None if rt is None else rt >= 500)]
