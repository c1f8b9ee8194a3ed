"""Workload 3: quad_fl.yaml as a batch, `compile(load(...), batch=N)` stepped by FusedSimulation
(and, for the largest N, by CSimulation -- what the default backend, auto, runs where a C
compiler is found: each instance on the scalar C code -- and by NumbaSimulation on 1 thread and
on every core).

N = 1, 100 and 10,000 identical instances (fewer steps for the large batch), reported as
CPU time per simulation-step, i.e. CPU time / (N * steps), against the hand-written batched
numpy baseline (`quad_baseline.run_numpy`, state (18, N)) at the same N; for the largest N also
that loop keeping its 18 states every step (what keeping traces costs any program: the copies,
and the kernel's zeroing of the fresh memory, 336 MB for 200 steps of 10,000 instances).
Every instance's final z and psi are checked against the scalar Python baseline after the
same steps.
"""
from __future__ import annotations

import time

import numpy as np

from . import quad_baseline as qb
from .common import QUAD_FL, Row, cpu_time, per_step, ratio

WORKLOAD = "batch"
TITLE = "3. quad_fl.yaml batched (N instances step together)"
ABOUT = ("CPU time per simulation-step = CPU time / (N x steps), median of 3 runs; `vs numpy` is "
         "against the hand-written batched numpy baseline at the same N. `error` is the largest "
         "|dz| or |dpsi| over the N instances at the end of the run against the scalar Python "
         "baseline. `x real time` is simulated instance-seconds per CPU second.")
COLUMNS = ["system", "N", "steps", "CPU us/step", "vs numpy", "x real time", "error", "note"]

DT = qb.DT
STEPS = {1: 2_000, 100: 1_000, 10_000: 200}
QUICK = {1: 100, 100: 50, 10_000: 10}


def _final_error(z: np.ndarray, psi: np.ndarray, steps: int) -> float:
    s = qb.run_python(steps)
    return float(max(np.max(np.abs(z - s[2])), np.max(np.abs(psi - s[8]))))


def run(quick: bool) -> list[Row]:
    from blockrun.engine import FusedSimulation, compile, load

    plan_steps = QUICK if quick else STEPS
    diagram = load(QUAD_FL)
    rows: list[Row] = []
    for n, steps in plan_steps.items():
        t0 = time.process_time()
        sim = FusedSimulation(compile(diagram, batch=n))
        build = time.process_time() - t0

        rows.append(_recorded_row(sim, "blockrun fused", n, steps,
                                  f"FusedSimulation.run (records 21 signals); compile + codegen {build:.2f} s CPU"))
        if n == max(plan_steps):
            def step_batch(sim=sim, steps=steps):
                sim.reset()
                sim.step(steps)
            cpu, _ = cpu_time(step_batch)
            rows.append(Row(WORKLOAD, "blockrun fused, step()", instances=n, steps=steps,
                            cpu_s_per_step=cpu / (n * steps), note="no recording"))
        del sim
    rows += _c_rows(diagram, max(plan_steps), plan_steps[max(plan_steps)])
    rows += _numba_rows(diagram, max(plan_steps), plan_steps[max(plan_steps)])
    for n, steps in plan_steps.items():
        if n == 1:
            continue  # a batch of one is the scalar baseline's job (workload 2)
        cpu, S = cpu_time(lambda: qb.run_numpy(steps, n))
        rows.append(Row(WORKLOAD, "numpy (hand-written, batched)", instances=n, steps=steps,
                        cpu_s_per_step=cpu / (n * steps), error=_final_error(S[2], S[8], steps),
                        error_what=f"at {steps * DT:g} s", note="quad_baseline.run_numpy, state (18, N)"))
        if n == max(plan_steps):  # what keeping traces costs a hand-written loop: context, not the baseline
            cpu, kept = cpu_time(lambda: qb.run_numpy(steps, n, keep=True))
            rows.append(Row(WORKLOAD, "numpy (hand-written, batched), keeping its state", instances=n, steps=steps,
                            cpu_s_per_step=cpu / (n * steps), error=_final_error(kept[-1][2], kept[-1][8], steps),
                            error_what=f"at {steps * DT:g} s",
                            note="run_numpy(keep=True): the 18 states of every step kept, (steps + 1, 18, N)"))
            del kept
    for r in rows:
        r.vs_numpy = ratio(r.cpu_s_per_step, per_step(rows, "numpy (hand-written, batched)", r.instances))
        r.x_real_time = ratio(DT, r.cpu_s_per_step)
    return rows


def _c_rows(diagram, n: int, steps: int) -> list[Row]:
    """The C backend on the largest batch (auto's choice where a C compiler is found)."""
    from blockrun.engine import compile
    from blockrun.engine.backends.c_backend import CSimulation
    from blockrun.engine.backends.numba_backend import BackendUnavailable
    t0 = time.process_time()
    try:
        sim = CSimulation(compile(diagram, batch=n))
    except BackendUnavailable:  # no C compiler here
        return []
    build = time.process_time() - t0
    return [_recorded_row(sim, C_ROW, n, steps,
                          f"CSimulation.run (records 21 signals); compile + C {build:.2f} s CPU (library cached)")]


C_ROW = "blockrun c (the default, auto)"


def _numba_rows(diagram, n: int, steps: int) -> list[Row]:
    """The numba backend on the largest batch, its instances on 1 thread and on every core:
    CPU time per simulation-step (the threads' CPU summed) and, in the note, the wall time."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return []
    import os
    from blockrun.engine import compile
    from blockrun.engine.backends.numba_backend import NumbaSimulation
    plan = compile(diagram, batch=n)
    rows = []
    for threads in sorted({1, os.cpu_count() or 1}):
        sim = NumbaSimulation(plan, threads=threads)
        sim.run(DT)  # compiles (cached on disk), not timed
        rows.append(_recorded_row(sim, f"blockrun numba, {threads} thread{'s' if threads > 1 else ''}", n, steps,
                                  f"NumbaSimulation(threads={threads}).run (records 21 signals)", wall=True))
    return rows


def _recorded_row(sim, system: str, n: int, steps: int, note: str, wall: bool = False) -> Row:
    """`sim` run from its initial state for `steps` steps, recording: CPU time per
    simulation-step (and, with `wall`, the wall time in the note), every instance's final z and
    psi checked against the scalar Python baseline."""
    def run_batch():
        sim.reset()
        return sim.run(steps * DT)
    cpu, rec = cpu_time(run_batch)
    if wall:
        from .common import wall_time
        seconds, _ = wall_time(run_batch)
        note += f"; wall {1e6 * seconds / (n * steps):.3g} us per simulation-step"
    z, psi = rec.column("z")[-1], rec.column("psi")[-1]
    return Row(WORKLOAD, system, instances=n, steps=steps, cpu_s_per_step=cpu / (n * steps),
               error=_final_error(z, psi, steps), error_what=f"at {steps * DT:g} s", note=note)


def targets(rows: list[Row]) -> list[tuple[str, str, bool | None]]:
    n = max(r.instances for r in rows)
    numpy = per_step(rows, "numpy (hand-written, batched)", n)
    r = ratio(per_step(rows, "blockrun fused", n), numpy)
    c = ratio(per_step(rows, C_ROW, n), numpy)
    out = [(f"batch: N = {n:,} fused <= 1.5x the hand-written batched numpy per simulation-step",
            "" if r is None else f"{r:.2f}x", None if r is None else r <= 1.5),
           (f"batch: N = {n:,} fused <= 1.2x the hand-written batched numpy per simulation-step",
            "" if r is None else f"{r:.2f}x", None if r is None else r <= 1.2)] + _kept_context(rows, n)
    if c is not None:
        out.append((f"batch: N = {n:,} on the default backend (auto: C) <= 1.2x the hand-written batched "
                    f"numpy per simulation-step (issue 14)", f"{c:.2f}x", c <= 1.2))
    return out


def _kept_context(rows: list[Row], n: int) -> list[tuple[str, str, bool | None]]:
    """The same ratio against the hand-written loop that also keeps its rows (context for the
    target above, whose baseline keeps nothing; not the target's measure)."""
    kept = per_step(rows, "numpy (hand-written, batched), keeping its state", n)
    r = ratio(per_step(rows, "blockrun fused", n), kept)
    if kept is None or r is None:
        return []
    return [("  context: the same against the hand-written loop keeping its 18 states every step",
             f"{r:.2f}x", r <= 1.2)]
