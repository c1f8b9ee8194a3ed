"""The run settings of a compile: t_end, dt, the number of steps and the solver.

Each comes from the caller (the command line, an embedding host) when given, else from the
diagram's ``simulation:`` section (an expression there may use the diagram's params), else
from the default; a bad value is a located error that points at where it was written.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base import limits
from ..base.errors import DiagramError, Location
from ..format.diagram import Diagram
from ..model.solvers import SOLVER_NAMES, steps_in
from .elaborate import Elaborated


@dataclass(frozen=True)
class Settings:
    """Resolved run settings: seconds, seconds, a step count and a solver name."""

    t_end: float
    dt: float
    n_steps: int
    solver: str


def resolve_settings(d: Diagram, el: Elaborated, t_end: Any, dt: Any, solver: Any) -> Settings:
    """The settings of `d` (params evaluated in `el`), the caller's `t_end`, `dt`, `solver` winning."""
    def value(key: str, given: Any, default: Any) -> float:
        raw = given if given is not None else d.sim_value(key, default)
        loc = Location("<command line>") if given is not None else d.sim_loc(key)
        if isinstance(raw, bool):
            raise DiagramError(f"simulation.{key} must be a number", loc)
        if isinstance(raw, str):
            v = el.scope.evaluate(raw, loc, what=f"simulation.{key}")
        elif isinstance(raw, (int, float)):
            v = raw
        else:
            raise DiagramError(f"simulation.{key} must be a number or an expression", loc)
        try:
            v = float(np.asarray(v)) if np.ndim(v) == 0 else math.nan
        except (OverflowError, TypeError, ValueError):  # an integer beyond a float's range
            v = math.nan
        if not math.isfinite(v):
            raise DiagramError(f"simulation.{key} must be a finite number", loc)
        return v

    dt_v = value("dt", dt, 1e-3)
    t_v = value("t_end", t_end, 10.0)
    if dt_v <= 0:
        raise DiagramError(f"simulation.dt must be positive, got {dt_v:g}",
                           d.sim_loc("dt") if dt is None else Location("<command line>"))
    if t_v < 0:
        raise DiagramError(f"simulation.t_end must be >= 0, got {t_v:g}",
                           d.sim_loc("t_end") if t_end is None else Location("<command line>"))
    steps = t_v / dt_v  # may overflow to inf (t_end 1e308, dt 5e-324): compared before int()
    if not steps <= limits.get("steps"):
        # point at what the file set: its t_end, else its dt (t_end came from the caller)
        where = (d.sim_loc("t_end") if t_end is None else d.sim_loc("dt") if dt is None
                 else Location("<command line>"))
        count = f"{steps:.3g} steps" if math.isfinite(steps) else "beyond any float (it overflows)"
        raise DiagramError(f"t_end / dt = {count}, more than {limits.get('steps'):,} steps", where,
                           hint="increase dt or shorten t_end; " + limits.how_to_raise("steps"))
    n_steps = steps_in(t_v, dt_v)
    sol = solver if solver is not None else d.sim_value("solver", "rk4")
    if sol not in SOLVER_NAMES:
        raise DiagramError(f"unknown solver {sol!r}", Location("<command line>"),
                           hint="solvers: " + ", ".join(SOLVER_NAMES))
    return Settings(t_v, dt_v, n_steps, sol)
