"""Monte Carlo batches: `--monte-carlo N` draws of `--vary` params, seeded from one `--seed`.

    blockrun run quad_fl.yaml --monte-carlo 200 --vary m=normal(5, 0.25) --vary kd=uniform(0.1, 0.2) \\
        --vary k1_z=4,6,8 --seed 7

Each draw j (0 <= j < N) takes its values from a random generator seeded with (seed, j) only,
so a draw does not depend on N, on the other draws or on the machine: draw 17 of a 100-draw
run equals draw 17 of a 10,000-draw run. With a `--sweep` grid, every grid point gets the
same N draws (common random numbers: differences between grid points are not noise). Every
block with a `seed` param (noisy sensors) gets, per draw, a seed derived from (seed, j, its
path), so the noise differs between draws and is the same at every grid point.
"""
from __future__ import annotations

import difflib
import hashlib
import re
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..base.errors import DiagramError, Location
from ..base.expr import FUNCTIONS
from .cmdline import number, split_values

_CALL = re.compile(r"^(normal|uniform)\((.*)\)$")
_FUNCTION = re.compile(r"^([A-Za-z_]\w*)\s*\(")
_COMMAND_LINE = Location("<command line>")
HINT = "for example --vary m=normal(5, 0.25), --vary kd=uniform(0.1, 0.2) or --vary k1_z=4,6,8"


@dataclass(frozen=True)
class Vary:
    """One `--vary NAME=...`: a normal or uniform distribution, or a list of values to pick from."""

    name: str
    kind: str                 # normal | uniform | choice
    args: tuple               # (mu, sigma) | (low, high) | the values' texts
    text: str

    def draw(self, rng: np.random.Generator) -> str:
        """One value, as the text of a param override (floats written to read back exactly)."""
        if self.kind == "normal":
            return repr(float(rng.normal(*self.args)))
        if self.kind == "uniform":
            return repr(float(rng.uniform(*self.args)))
        return self.args[int(rng.integers(len(self.args)))]


def _numbers(text: str, item: str) -> tuple[float, float]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 2:
        raise DiagramError(f"--vary {item!r}: expected two numbers in the parentheses", _COMMAND_LINE, hint=HINT)
    return number(parts[0], "--vary"), number(parts[1], "--vary")


def parse_vary(items: Sequence[str]) -> list[Vary]:
    """The `--vary` options, checked: a name once, normal(mu, sigma >= 0), uniform(low < high)."""
    out: list[Vary] = []
    for item in items:
        name, eq, spec = (part.strip() for part in item.partition("="))
        if not eq or not name or not spec:
            raise DiagramError(f"--vary {item!r}: expected NAME=DISTRIBUTION", _COMMAND_LINE, hint=HINT)
        if any(v.name == name for v in out):
            raise DiagramError(f"--vary {name} is given twice", _COMMAND_LINE, hint="vary each param once")
        m, call = _CALL.match(spec), _FUNCTION.match(spec)
        if m:
            kind, (a, b) = m.group(1), _numbers(m.group(2), item)
            if kind == "normal" and not b >= 0:
                raise DiagramError(f"--vary {item!r}: sigma must be >= 0, got {b:g}", _COMMAND_LINE, hint=HINT)
            if kind == "uniform" and not a < b:
                raise DiagramError(f"--vary {item!r}: uniform(low, high) needs low < high", _COMMAND_LINE, hint=HINT)
            out.append(Vary(name, kind, (a, b), spec))
        elif call and call.group(1) not in FUNCTIONS:
            word = call.group(1)
            near = difflib.get_close_matches(word, ["normal", "uniform"], n=1)
            raise DiagramError(f"--vary {item!r}: unknown distribution '{word}'", _COMMAND_LINE,
                               hint=f"did you mean '{near[0]}'?" if near else
                               "distributions: normal(mu, sigma), uniform(low, high), or values V1,V2,...")
        else:
            values = tuple(v for v in split_values(spec))
            if not values or any(not v for v in values):
                raise DiagramError(f"--vary {item!r}: expected values V1,V2,...", _COMMAND_LINE, hint=HINT)
            out.append(Vary(name, "choice", values, spec))
    return out


def derived_seed(base: int, draw: int, path: str) -> int:
    """A block's noise seed for one draw: a hash of (base seed, draw, block path), below 2**53."""
    digest = hashlib.sha256(f"{base}:{draw}:{path}".encode()).digest()
    return int.from_bytes(digest[:8], "little") & (2 ** 53 - 1)


def seeded_blocks(plan: Any) -> list[str]:
    """The paths of the blocks with a `seed` param (their noise is reseeded per draw)."""
    return list(plan.seeds)


def instances(grid: list[dict[str, str]] | None, n: int, varies: list[Vary], seed: int,
              seeded: list[str]) -> list[dict[str, str]]:
    """The batch: every grid point (or one empty point) times the n draws, grid-major."""
    draws = []
    for j in range(n):
        rng = np.random.default_rng([seed, j])
        values = {v.name: v.draw(rng) for v in varies}
        values.update({f"{path}.seed": str(derived_seed(seed, j, path)) for path in seeded})
        draws.append(values)
    points = grid or [{}]
    for point in points:
        clash = sorted(set(point) & {v.name for v in varies})
        if clash:
            raise DiagramError(f"'{clash[0]}' is both swept and varied", _COMMAND_LINE,
                               hint="give each param to --sweep or to --vary, not both")
    return [{**point, **values} for point in points for values in draws]
