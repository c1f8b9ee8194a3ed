"""Explicit fixed-step Runge-Kutta solvers: their names, Butcher tableaus and the stage program.

This module is the one place that knows the solvers. The interpreter
(`blockrun.engine.backends.simulation`) and the code generator (`blockrun.engine.plan.codegen`) both
execute the same `StageProgram`, so a step is the same arithmetic, in the same order, on
every backend:

    k_0 = f(t, x)
    y_s = x + w_s0 * k_0 + w_s1 * k_1 + ...        (w_sj = h * a_sj, zero weights left out)
    k_s = f(t + h * c_s, y_s)                       s = 1 .. stages - 1
    x'  = x + h * b_0 * k_0 + h * b_1 * k_1 + ...   (the end of the step)
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Tableau:
    """c: stage times (fractions of the step); a: stage weights; b: final weights; order."""

    name: str
    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    order: int

    def program(self, h: float) -> "StageProgram":
        """The stages of one step of `h` seconds, with the weights multiplied out."""
        stages = tuple(Stage(self.c[s] * h, _terms(h, self.a[s])) for s in range(1, len(self.c)))
        return StageProgram(stages, _terms(h, self.b))


#: (stage index j, weight h * a_j) for each non-zero coefficient, in stage order.
Terms = tuple[tuple[int, float], ...]


def _terms(h: float, coefficients: tuple[float, ...]) -> Terms:
    return tuple((j, h * a) for j, a in enumerate(coefficients) if a)


@dataclass(frozen=True)
class Stage:
    """An intermediate stage: its time offset in seconds (t + offset) and its state's terms."""

    offset: float
    terms: Terms


@dataclass(frozen=True)
class StageProgram:
    """A step as data: the stages after the first (which is always f(t, x)) and the end terms."""

    stages: tuple[Stage, ...]
    end: Terms


SOLVERS: dict[str, Tableau] = {
    "euler": Tableau("euler", (0.0,), ((),), (1.0,), 1),
    "heun": Tableau("heun", (0.0, 1.0), ((), (1.0,)), (0.5, 0.5), 2),
    "rk4": Tableau("rk4", (0.0, 0.5, 0.5, 1.0), ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
                   (1 / 6, 1 / 3, 1 / 3, 1 / 6), 4),
}

#: The solver names a diagram (``simulation.solver``) and the command line (``--solver``) take.
SOLVER_NAMES: tuple[str, ...] = tuple(SOLVERS)


def steps_in(t_end: float, dt: float) -> int:
    """Whole steps of `dt` in `t_end` seconds: t_end / dt rounded down, a step that is short
    by rounding only (1e-9 of a step) counted (0.3 / 0.1 is 3 steps, not 2)."""
    return int(math.floor(t_end / dt + 1e-9))
