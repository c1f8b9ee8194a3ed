"""Sources (no inputs, one output ``out``): Constant, Step, Ramp, Sine, Clock, Timeline.

Smooth sources (Ramp, Sine, Clock, a ``linear`` Timeline) are evaluated at each solver
stage's own time. Sources with jumps (Step, a ``hold`` Timeline) set `holds_within_step`:
the engine evaluates them once per step at t_k and holds the value over the stages.

A jump scheduled at time T happens at the first step t_k = k * dt with
``t_k >= T - 1e-9 * max(1, |T|)``: the tolerance makes a step time that is a multiple of
dt switch exactly at that step even when k * dt lands a hair below T through rounding
(with dt = 0.3, step 3 is at ``3 * 0.3 = 0.8999999999999999``, below a step time of 0.9).
The tolerance is far below any realistic step, so no jump comes a step early.
"""
from __future__ import annotations

from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BeforeValidator, Field, WithJsonSchema, model_validator

from blockrun.engine import Block, Bounds, ParamsModel, Port, Scalar, ScalarOrVector, Vector, ops, register
from blockrun.engine.model.params import _EXPR_SCHEMA, NUMERIC, _num_schema, _reject_bool, _vec_schema, field_error

#: Relative tolerance of jump times (see the module docstring).
JUMP_TOL = 1e-9


def _jump_edge(times: np.ndarray) -> np.ndarray:
    """Jump times moved earlier by the rounding tolerance: switch when ``t >= edge``."""
    return times - JUMP_TOL * np.maximum(1.0, np.abs(times))


def batch_cells(e, p, cells: list) -> list:
    """Hand-written source cells (Timeline, Joystick) as (N,) arrays in batch mode: made of
    literals and t only, they would be Python numbers, and every cell of a batch is an array
    (np.full also copies an (N,) array)."""
    return [f"np.full({p.batch_size}, {c})" for c in cells] if e.batch else cells


def count_le(edges: list, t: str) -> str:
    """Fused-code expression for the number of sorted literal `edges` that are <= t.

    A balanced binary search written out as nested conditionals (the generated code has no
    helper functions), equal to ``np.searchsorted(edges, t, side="right")``. The result is a
    Python int in both modes, since t is a float and the edges literals.
    """
    def node(lo: int, hi: int) -> str:  # the count lies in [lo, hi]
        if lo == hi:
            return str(lo)
        mid = (lo + hi) // 2
        return f"({node(lo, mid)} if {t} < {edges[mid]} else {node(mid + 1, hi)})"
    return node(0, len(edges))


def pick(cells: list, k: str) -> str:
    """Fused-code expression selecting cell k (an int expression) of `cells`."""
    return f"({', '.join(cells)},)[{k}]"



def check_increasing(model, name: str, times) -> None:
    """Raise a located error on field `name` of `model` unless `times` is strictly increasing."""
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            raise field_error(model, name, f"{name} must be strictly increasing: {name}[{i}] = {times[i]} "
                                           f"is not greater than {name}[{i - 1}] = {times[i - 1]}")


#: A time (or times) at which a source changes [s]: finite, an instant of the run (an infinite
#: one would make the tolerance of `_jump_edge`, or an interpolation weight, NaN).
Time = Annotated[Scalar, Bounds()]
Times = Annotated[Vector, Bounds()]


class _ConstantParams(ParamsModel):
    value: ScalarOrVector = Field(0.0, description="the output value, a number or a vector [output unit]")


@register
class Constant(Block):
    """A constant: ``out = value``.

    Ports: ``out`` (float; scalar, or vector of ``len(value)``). Units: those of ``value``.
    """

    family = "sources"
    outputs = (Port("out"),)
    Params = _ConstantParams
    broadcast_params = ("value",)

    def output(self, t, u, x, xd, p):
        return p.value


class _StepParams(ParamsModel):
    time: Time = Field(1.0, description="time of the jump [s]")
    before: ScalarOrVector = Field(0.0, description="output before the jump, a number or a vector [output unit]")
    after: ScalarOrVector = Field(1.0, description="output from the jump on, a number or a vector [output unit]")


@register
class Step(Block):
    """A step: ``out = before`` for ``t < time``, ``out = after`` for ``t >= time``.

    The jump happens at the first step with ``t >= time - 1e-9 * max(1, |time|)``, so
    that a step time on the grid of dt switches at that step despite rounding. The value is
    held over the solver's intermediate stages (the jump is at a step boundary).
    Ports: ``out`` (float; scalar, or vector: the broadcast of ``before`` and ``after``).
    Units: ``time`` in s; ``out`` in the unit of ``before``/``after``.
    """

    family = "sources"
    outputs = (Port("out"),)
    Params = _StepParams
    broadcast_params = ("time", "before", "after")
    holds_within_step = True

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        p.edge = _jump_edge(p.time)
        return p

    def output(self, t, u, x, xd, p):
        return np.where(t >= p.edge, p.after, p.before)


class _RampParams(ParamsModel):
    slope: ScalarOrVector = Field(1.0, description="rate of rise after `start`, a number or a vector [unit/s]")
    start: Time = Field(0.0, description="time the ramp starts [s]")
    initial: ScalarOrVector = Field(0.0, description="output up to `start`, a number or a vector [unit]")


@register
class Ramp(Block):
    """A ramp: ``out = initial + slope * max(t - start, 0)``.

    Ports: ``out`` (float; scalar, or vector: the broadcast of ``slope`` and ``initial``).
    Units: ``start`` in s, ``slope`` in unit/s, ``initial`` and ``out`` in unit.
    """

    family = "sources"
    outputs = (Port("out"),)
    Params = _RampParams
    broadcast_params = ("slope", "start", "initial")

    def output(self, t, u, x, xd, p):
        return p.initial + p.slope * np.maximum(t - p.start, 0.0)


class _SineParams(ParamsModel):
    amplitude: ScalarOrVector = Field(1.0, description="peak amplitude, a number or a vector [output unit]")
    frequency: Scalar = Field(1.0, description="frequency [Hz]")
    phase: Scalar = Field(0.0, description="phase at t = 0 [rad]")
    bias: ScalarOrVector = Field(0.0, description="offset added to the sine, a number or a vector [output unit]")


@register
class Sine(Block):
    """A sine wave: ``out = bias + amplitude * sin(2 * pi * frequency * t + phase)``.

    Ports: ``out`` (float; scalar, or vector: the broadcast of ``amplitude`` and ``bias``).
    Units: ``frequency`` in Hz (cycles per second, not rad/s), ``phase`` in rad,
    ``out`` in the unit of ``amplitude`` and ``bias``.
    """

    family = "sources"
    outputs = (Port("out"),)
    Params = _SineParams
    broadcast_params = ("amplitude", "frequency", "phase", "bias")

    def output(self, t, u, x, xd, p):
        return p.bias + p.amplitude * np.sin(2.0 * np.pi * p.frequency * t + p.phase)


@register
class Clock(Block):
    """The simulation time: ``out = t``.

    Ports: ``out`` (float, scalar). Units: s.
    """

    family = "sources"
    outputs = (Port("out", shape=(), unit="s"),)

    def output(self, t, u, x, xd, p):
        return ops.full(p.batch_size, t)


def _rows(value, info):
    """Evaluate expressions like any numeric param; a bare number is not a list of rows."""
    value = _reject_bool(value, info)
    if not isinstance(value, list):
        raise ValueError("expected a list of rows, one per entry of `times` "
                         "(each a number, or a list of numbers for a vector output)")
    return value


#: One row per time: numbers (scalar output) or equal-length lists of numbers (vector output).
Rows = Annotated[list[Union[float, list[float]]], BeforeValidator(_rows), NUMERIC,
                 WithJsonSchema({"anyOf": [{"type": "array", "items": {"anyOf": [_num_schema, _vec_schema]}},
                                           _EXPR_SCHEMA]})]


class _TimelineParams(ParamsModel):
    times: Times = Field(..., description="breakpoint times, strictly increasing, at least one [s]")
    values: Rows = Field(..., description="one row per time: a number, or a list of numbers for a "
                                          "vector output; all rows the same length [output unit]")
    interpolation: Literal["linear", "hold"] = Field(
        "linear", description="'linear' between breakpoints, or 'hold' the row of the last time <= t")

    @model_validator(mode="after")
    def _check(self):
        times, values = self.times, self.values
        if not times:
            raise field_error(self, "times", "times needs at least one entry")
        check_increasing(self, "times", times)
        if len(values) != len(times):
            raise field_error(self, "values", f"values needs one row per time: {len(times)} times but "
                                              f"{len(values)} rows")
        kinds = [len(v) if isinstance(v, list) else "number" for v in values]
        if len(set(kinds)) > 1 or 0 in kinds:
            raise field_error(self, "values", "rows of values must all be numbers or all be lists of the "
                                              f"same non-zero length, got row lengths {kinds}")
        return self


@register
class Timeline(Block):
    """A table of values over time: breakpoints ``times`` [s] with one row of ``values`` each.

    ``linear``: ``out = v[i] + (t - t[i]) / (t[i+1] - t[i]) * (v[i+1] - v[i])`` for
    ``t[i] <= t < t[i+1]``; the first row before ``t[0]`` and the last row after the end.
    ``hold``: ``out = v[i]`` for the last ``t[i] <= t`` (the first row before ``t[0]``); its jumps
    use the same rounding tolerance as `Step` and happen at step boundaries (held over the stages).
    Ports: ``out`` (float; scalar if the rows are numbers, vector of n if they are lists of n).
    Units: ``times`` in s; ``out`` in the unit of ``values``. ``times`` and ``values`` may vary
    per batch instance (same lengths).
    """

    example = {"times": [0.0, 1.0], "values": [0.0, 2.0]}
    not_traced = ("looks t up in its breakpoint table (np.searchsorted, then indexes rows by the result), "
                  "which a trace of elementwise operations cannot express: emit_output writes the search "
                  "out as nested conditionals; breakpoints that vary per instance call the numpy method")

    family = "sources"
    outputs = (Port("out"),)
    Params = _TimelineParams

    def __init__(self, params):
        super().__init__(params)
        self.holds_within_step = params.interpolation == "hold"

    def infer_shapes(self, in_shapes):
        first = self.params.values[0]
        return [(len(first),) if isinstance(first, list) else ()]

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        p.edges = _jump_edge(p.times) if self.holds_within_step else p.times  # (N, T)
        # When every instance has the same breakpoints, one binary search serves the batch.
        p.shared = bool(np.all(p.edges == p.edges[:1]))
        p.rows = np.arange(n)
        p.last = p.times.shape[1] - 1
        return p

    def output(self, t, u, x, xd, p):
        if p.shared:
            k = np.full(p.batch_size, np.searchsorted(p.edges[0], t, side="right"))
        else:
            k = np.count_nonzero(p.edges <= t, axis=1)
        lo = np.maximum(k - 1, 0)  # index of the last breakpoint <= t (0 before the first)
        v0 = p.values[p.rows, lo]
        if self.holds_within_step:
            return v0
        hi = np.minimum(k, p.last)  # == lo before the first and after the last breakpoint
        t0, t1 = p.times[p.rows, lo], p.times[p.rows, hi]
        inside = hi > lo
        w = np.where(inside, (t - t0) / np.where(inside, t1 - t0, 1.0), 0.0)
        if v0.ndim > 1:
            w = w[:, None]
        return v0 + w * (p.values[p.rows, hi] - v0)

    def emit_output(self, e, p):
        if not p.shared:  # breakpoints that vary per instance: the numpy method
            return NotImplemented
        n_t = p.times.shape[1]
        k = e.let(count_le(e.cells(p.edges[:1]), e.t))
        # tables over k = 0..n_t (the count of breakpoints <= t), as the numpy method indexes;
        # in batch mode some entries may be literals, so the selected cell is made an array
        ks = np.arange(n_t + 1)
        lo, hi = np.maximum(ks - 1, 0), np.minimum(ks, p.last)
        vals = p.values.reshape(p.batch_size, n_t, -1)
        m = vals.shape[2]
        v0 = e.cells(vals[:, lo, :])  # cell of (k, j) at k * m + j
        if self.holds_within_step:
            e.out(0, batch_cells(e, p, [pick(v0[j::m], k) for j in range(m)]))
            return
        t0 = e.cells(p.times[:1, lo])
        span = e.cells(p.times[:1, hi] - p.times[:1, lo])  # the same subtraction as at run time
        dv = e.cells(vals[:, hi, :] - vals[:, lo, :])
        w = e.let(f"(({e.t} - {pick(t0, k)}) / {pick(span, k)} if 0 < {k} < {n_t} else 0.0)")
        cells = [f"({pick(v0[j::m], k)} + {w} * {pick(dv[j::m], k)})" for j in range(m)]
        e.out(0, batch_cells(e, p, cells))
