"""The virtual remote controller of the paper's Figure 2: a Joystick with two sticks.

A *source* gives the four raw stick values ``[left_x, left_y, right_x, right_y]``; the
block then clips them to [-1, 1] and applies the dead band, the same for every source.
Sources are small functions ``(t, u, p) -> (N, 4)`` in `SOURCES`; a new one (a gamepad, a
network link) is a function and a name in the `source` Literal.
"""
from __future__ import annotations

from typing import Annotated, Any, Callable, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from blockrun.blocks.sources import _jump_edge, batch_cells, count_le, pick
from blockrun.engine import Block, Bounds, Matrix, ParamsModel, Port, Scalar, register
from blockrun.engine.model.params import field_error

STICKS = ("left_x", "left_y", "right_x", "right_y")


def _from_script(t: float, u: tuple, p: Any) -> np.ndarray:
    """The row of the last script time <= t (the jump tolerance of `Step`), neutral before the first."""
    k = np.count_nonzero(p.edges <= t, axis=1)                    # rows reached, (N,)
    row = p.script[p.rows, np.maximum(k - 1, 0), 1:]              # (N, 4)
    return np.where((k > 0)[:, None], row, 0.0)


def _from_host(t: float, u: tuple, p: Any) -> np.ndarray:
    """The value last set by ``Simulation.set_input(path, [lx, ly, rx, ry])``."""
    return u[0]


SOURCES: dict[str, Callable[[float, tuple, Any], np.ndarray]] = {"script": _from_script, "input": _from_host}


class _JoystickParams(ParamsModel):
    deadband: Annotated[Scalar, Bounds(ge=0, lt=1)] = Field(0.0, description="half-width of the dead band around neutral, "
                                              "0 <= deadband < 1 [-]")
    source: Literal["script", "input"] = Field(
        "script", description="'script': the rows of `script`; 'input': set by the host with "
                              "Simulation.set_input(path, [left_x, left_y, right_x, right_y]) "
                              "(a script, if given, is then checked but ignored)")
    script: Optional[Matrix] = Field(
        None, description="rows [t, left_x, left_y, right_x, right_y], t strictly increasing [s], "
                          "values in [-1, 1]; required with source 'script', ignored with 'input' [s, -]")

    @model_validator(mode="after")
    def _check_script(self):
        rows = self.script

        def error(message: str) -> Exception:
            return field_error(self, "script", message)

        if self.source != "script" and rows is None:
            return self
        # With source 'input' a script is ignored (so `--set joystick.source=input` switches a
        # scripted joystick to the host without removing its script), but still checked: a
        # broken script is a mistake in the file whichever source is chosen.
        if not rows:
            raise error("source 'script' needs a script: a non-empty list of rows "
                        "[t, left_x, left_y, right_x, right_y]")
        for i, r in enumerate(rows):
            if len(r) != 5:
                raise error(f"script row {i} has {len(r)} numbers; expected 5: "
                            "[t, left_x, left_y, right_x, right_y]")
            if not np.isfinite(r[0]):
                raise error(f"script row {i}: time must be finite, got {r[0]}")
            if not all(-1.0 <= v <= 1.0 for v in r[1:]):
                raise error(f"script row {i}: stick values must lie in [-1, 1], got {r[1:]}")
            if i and not r[0] > rows[i - 1][0]:
                raise error(f"script times must be strictly increasing: row {i} has t = {r[0]}, "
                            f"row {i - 1} has t = {rows[i - 1][0]}")
        return self


@register
class Joystick(Block):
    """Two sticks of a remote controller, each axis in [-1, 1] (0 is neutral).

    ``out = sign(v) * max(|v| - deadband, 0) / (1 - deadband)`` with ``v = clip(raw, -1, 1)``: the
    dead band zeroes small deflections and the rescaling keeps the full range (|v| = 1 gives 1).
    Sources of ``raw``: ``script`` holds the row of the last time <= t (jumps at step boundaries,
    with `Step`'s rounding tolerance; neutral before the first row); ``input`` is host-driven: the
    host sets ``[left_x, left_y, right_x, right_y]`` with ``Simulation.set_input(path, v)`` (neutral
    until then) and values outside [-1, 1] are clipped (script values outside it are errors); a
    ``script`` given with source ``input`` is checked but ignored, so ``--set joystick.source=input``
    switches a scripted joystick to the host (what ``blockrun fly`` does).
    Both hold over the solver's stages (evaluated once per step at t_k).
    Ports: no inputs -> ``left_x``, ``left_y``, ``right_x``, ``right_y`` (float, scalars) [-]. In the
    paper the left stick commands the yaw rate (x) and the vertical velocity (y), the right stick
    the desired angles theta_d (x) and phi_d (y); the scaling to physical units is the controller's.
    """

    example = {"script": [[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.5, 0.0, 0.0]]}

    family = "joystick"
    outputs = tuple(Port(name, shape=(), unit="-") for name in STICKS)
    Params = _JoystickParams
    holds_within_step = True

    def untraced_reason(self, p):
        if self.params.source == "script":
            return ("a script looks t up in its table of rows (np.searchsorted), which a trace of elementwise "
                    "operations cannot express: emit_output writes the search out as nested conditionals; "
                    "script times that vary per instance call the numpy method")
        return ""

    def host_input(self):
        return Port("sticks", shape=(4,)) if self.params.source == "input" else None

    def host_default(self, p):
        return np.zeros(4)

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        p.read = SOURCES[self.params.source]
        if self.params.source == "script":
            p.edges = _jump_edge(p.script[:, :, 0])  # (N, rows)
            p.rows = np.arange(n)
        p.scale = 1.0 / (1.0 - p.deadband[:, None])
        return p

    def output(self, t, u, x, xd, p):
        v = np.clip(p.read(t, u, p), -1.0, 1.0)
        out = np.sign(v) * np.maximum(np.abs(v) - p.deadband[:, None], 0.0) * p.scale
        return tuple(out[:, j].copy() for j in range(4))

    def emit_output(self, e, p):
        # A script takes one of len(script) + 1 values (neutral, then each row): tabulate the
        # outputs with the numpy formula and select by the count of script times <= t.
        if not np.all(p.edges == p.edges[:1]):
            return NotImplemented
        raw = np.concatenate([np.zeros((p.batch_size, 1, 4)), p.script[:, :, 1:]], axis=1)
        v = np.clip(raw, -1.0, 1.0)
        table = np.sign(v) * np.maximum(np.abs(v) - p.deadband[:, None, None], 0.0) * p.scale[:, :, None]
        k = e.let(count_le(e.cells(p.edges[:1]), e.t))
        cells = e.cells(table)  # cell of (row, stick) at row * 4 + stick
        for j in range(4):
            e.out(j, batch_cells(e, p, [pick(cells[j::4], k)]))
