"""Host inputs of a live flight: their names and columns, the stick trace (``sticks.csv``),
the joystick switch, and the exact replay of a trace.

A flight's host inputs are the plan's host inputs (`Plan.inports`): every top-level Inport and
every host-driven block (a Joystick with source 'input'). The trace has one row per step index
at which the values in effect changed (and one at step 0), plus a last row at the flight's final
step with the values in effect then:

    step,joystick.left_x,joystick.left_y,joystick.right_x,joystick.right_y
    0,0.0,0.0,0.0,0.0
    1234,0.0,0.5,0.0,0.0
    ...
    25000,0.0,0.0,0.0,0.0        <- the final step

A row's values are applied before the step from its step index is taken, in the live flight and
in the replay alike; that is what makes a replay reproduce the flight bit for bit.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ...base.errors import DiagramError, Location


@dataclass(frozen=True)
class HostSlot:
    """One host input of a plan: its name, kind, column names and neutral value."""

    name: str
    kind: str                   # "joystick", "inport" or the block type in lower case
    shape: tuple
    columns: tuple[str, ...]    # sticks.csv columns: 'joystick.left_x' ..., 'throttle' or 'u[0]' ...
    axes: tuple[str, ...]       # what the page labels each element with
    neutral: tuple[float, ...]  # the failsafe value: zeros for a joystick, an Inport's default

    @property
    def size(self) -> int:
        return len(self.columns)


def host_slots(plan: Any) -> list[HostSlot]:
    """The host inputs of `plan`, in the plan's order (the order of sticks.csv's columns)."""
    nodes = {nd.path: nd for nd in plan.nodes}
    slots = []
    for name, h in plan.inports.items():
        nd = nodes[name]
        size = int(np.prod(h.shape)) if h.shape else 1
        neutral = tuple(float(v) for v in np.asarray(h.default[0], dtype=float).reshape(-1))
        if nd.type == "Inport":
            kind = "inport"
            axes = ("",) if not h.shape else tuple(f"[{i}]" for i in range(size))
            columns = tuple(name + a for a in axes)
        else:
            kind = nd.type.lower()
            outs = tuple(nd.out_ports)
            axes = outs if len(outs) == size else tuple(str(i) for i in range(size))
            columns = tuple(f"{name}.{a}" for a in axes)
        slots.append(HostSlot(name, kind, tuple(h.shape), columns, axes, neutral))
    return slots


def scripted_joysticks(plan: Any) -> list[str]:
    """Paths of the Joystick blocks of `plan` that read a script."""
    return [nd.path for nd in plan.nodes
            if nd.type == "Joystick" and getattr(nd.block.params, "source", None) == "script"]


def live_overrides(diagram: Any, params: dict | None = None, **options: Any) -> tuple[dict, list[str]]:
    """`params` plus ``<path>.source: input`` for every scripted Joystick of the compiled
    diagram (their scripts are then ignored), and the list of the switched paths."""
    from ...plan.compiler import compile
    params = dict(params or {})
    switched = scripted_joysticks(compile(diagram, params=params, **options))
    return dict(params, **{f"{p}.source": "input" for p in switched}), switched


# -- the trace -------------------------------------------------------------------------------------


@dataclass
class StickTrace:
    """Rows (step, values) of a flight's host inputs; `values` flat, in `slots`' column order."""

    slots: list[HostSlot]
    rows: list[tuple[int, tuple[float, ...]]] = field(default_factory=list)
    end: int | None = None      # the flight's final step (the last row of sticks.csv)

    @property
    def columns(self) -> list[str]:
        return ["step"] + [c for s in self.slots for c in s.columns]

    def add(self, step: int, values: tuple[float, ...]) -> None:
        """The values in effect from `step` on (a row replaces one at the same step)."""
        if self.rows and self.rows[-1][0] == step:
            self.rows[-1] = (step, values)
        elif not self.rows or self.rows[-1][1] != values:
            self.rows.append((step, values))

    def values_at(self, step: int) -> tuple[float, ...] | None:
        """The values in effect at `step` (None before the first row)."""
        found = None
        for k, v in self.rows:
            if k > step:
                break
            found = v
        return found

    def write(self, path: Path) -> None:
        """sticks.csv (atomically): the rows, then the final step's row when `end` is set."""
        from ...output.atomic import atomic_write
        rows = list(self.rows)
        if self.end is not None and rows and rows[-1][0] < self.end:
            rows.append((self.end, rows[-1][1]))

        def write(f: Any) -> None:
            f.write(",".join(self.columns) + "\n")
            for k, values in rows:
                f.write(",".join([str(k)] + [repr(float(v)) for v in values]) + "\n")
        atomic_write(Path(path), write)


def read_trace(path: str | Path, slots: list[HostSlot]) -> StickTrace:
    """Read a sticks.csv for a plan with host inputs `slots`: located errors (file:line:col)
    for a file that does not fit. The last row is the flight's final step (`StickTrace.end`)."""
    path = Path(path)
    name = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DiagramError(f"--sticks {path}: {exc.strerror}", Location("<command line>"),
                           hint="give the sticks.csv of a live flight (blockrun fly writes it into its --out folder)") \
            from None
    except UnicodeDecodeError as exc:
        raise DiagramError(f"sticks file is not valid UTF-8 (byte {exc.start})", Location(name, 1, 1)) from None
    lines = list(csv.reader(text.splitlines()))
    want = StickTrace(slots).columns
    if not lines or not any(c.strip() for c in lines[0]):
        raise DiagramError("sticks file is empty: expected a header line " + ",".join(want), Location(name, 1, 1))
    header = [c.strip() for c in lines[0]]
    if header != want:
        i = next((j for j, (a, b) in enumerate(zip(header, want)) if a != b), min(len(header), len(want)))
        col = 1 + sum(len(c) + 1 for c in lines[0][:i])
        got = header[i] if i < len(header) else "(end of line)"
        expected = want[i] if i < len(want) else "(end of line)"
        raise DiagramError(f"sticks file column {i + 1} is {got!r}, expected {expected!r}", Location(name, 1, col),
                           hint=f"this diagram's host inputs give the header {','.join(want)} "
                                "(was the trace recorded with another diagram?)")
    trace = StickTrace(slots)
    last = -1
    for lineno, row in enumerate(lines[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        if len(row) != len(want):
            raise DiagramError(f"row has {len(row)} values for {len(want)} columns", Location(name, lineno, 1),
                               hint="one step index, then one value per host input column")
        col = 1
        values = []
        for j, cell in enumerate(row):
            text_cell = cell.strip()
            if j == 0:
                if not text_cell.isdigit():
                    raise DiagramError(f"step {text_cell!r} is not a non-negative whole number",
                                       Location(name, lineno, col))
                step = int(text_cell)
                if step <= last:
                    raise DiagramError(f"step {step} is not after the previous row's step {last}",
                                       Location(name, lineno, col), hint="steps must be strictly increasing")
                if last < 0 and step != 0:
                    raise DiagramError(f"the first row is at step {step}; expected step 0",
                                       Location(name, lineno, col),
                                       hint="a trace starts with the values in effect at step 0")
            else:
                try:
                    v = float(text_cell)
                except ValueError:
                    v = math.nan
                    finite = False
                else:
                    finite = math.isfinite(v)
                if not finite:
                    raise DiagramError(f"{want[j]} = {text_cell!r} is not a finite number",
                                       Location(name, lineno, col))
                values.append(v)
            col += len(cell) + 1
        trace.rows.append((step, tuple(values)))
        last = step
    if not trace.rows:
        raise DiagramError("sticks file has a header but no rows", Location(name, 2, 1),
                           hint="a trace has a row at step 0 and one at the flight's final step")
    trace.end = trace.rows[-1][0]
    return trace


def apply_values(sim: Any, slots: Iterable[HostSlot], values: tuple[float, ...]) -> None:
    """Set every host input of `sim` from a flat row of values."""
    pos = 0
    for s in slots:
        chunk = values[pos:pos + s.size]
        pos += s.size
        sim.set_input(s.name, chunk[0] if not s.shape else np.array(chunk).reshape(s.shape))
