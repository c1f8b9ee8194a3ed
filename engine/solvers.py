"""Explicit fixed-step Runge-Kutta solvers as Butcher tableaus."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tableau:
    """c: stage times (fractions of the step); a: stage weights; b: final weights; order."""

    name: str
    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    order: int


SOLVERS: dict[str, Tableau] = {
    "euler": Tableau("euler", (0.0,), ((),), (1.0,), 1),
    "heun": Tableau("heun", (0.0, 1.0), ((), (1.0,)), (0.5, 0.5), 2),
    "rk4": Tableau("rk4", (0.0, 0.5, 0.5, 1.0), ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
                   (1 / 6, 1 / 3, 1 / 3, 1 / 6), 4),
}
