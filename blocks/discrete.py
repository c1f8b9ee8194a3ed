"""Discrete blocks: UnitDelay, ZeroOrderHold, DiscreteIntegrator, RateLimiter, TrackHold.

They are sampled: outputs are computed at the sample hits t_k = j * Ts and held in
between; `update` runs at the same hits. ``sample_time = -1`` (`INHERIT`) means the
diagram's base step dt. Time is in seconds.
"""
from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field

from blockrun.engine import (INHERIT, Block, Bounds, ParamsModel, Port, Scalar, ScalarOrVector, ShapeError, broadcast,
                             lift, register)

_TS_DOC = "sample time Ts > 0, or -1 for the diagram's base step [s]"


SampleTime = Annotated[Scalar, Bounds(gt=0, or_value=INHERIT, unit="s")]


class _Sampled(Block):
    """Shared sample-time handling of the discrete blocks (not registered)."""

    def sample_time(self):
        ts = float(self.params.sample_time)
        return INHERIT if ts == INHERIT else ts

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        # The engine schedules one sample time per block, so a sweep may not vary it.
        ts = np.asarray(values.get("sample_time", self.params.sample_time), dtype=float)
        if np.any(ts != float(self.params.sample_time)):
            raise ValueError(f"{type(self).type_name}: sample_time must be the same for every batch "
                             f"instance, got {np.unique(ts).tolist()}")
        p.Ts = dt if self.sample_time() == INHERIT else float(self.params.sample_time)
        return p


# ----------------------------------------------------------------------------------------------


class _DelayParams(ParamsModel):
    sample_time: SampleTime = Field(INHERIT, description=_TS_DOC)
    initial: ScalarOrVector = Field(0.0, description="output before the first update (scalar or vector) [unit of in]")


@register
class UnitDelay(_Sampled):
    """Delay by one sample: ``out[k] = x[k]``, ``x[k+1] = in[k]``, ``x[0] = initial`` (z^-1).

    Ports: ``in`` (float, scalar or vector; no feedthrough) -> ``out`` (float, broadcast of
    ``in`` and ``initial``). Units: out has the unit of in; sample_time in seconds.
    """

    family = "discrete"
    unit_from_inputs = ("in",)
    inputs = (Port("in", feedthrough=False),)
    outputs = (Port("out"),)
    Params = _DelayParams
    broadcast_params = ("initial",)

    def fallback_shapes(self):
        return [self.param_shape("initial")]

    def dstate_shape(self, p):
        return p.out_shapes[0]

    def initial_dstate(self, p):
        return p.initial

    def output(self, t, u, x, xd, p):
        return xd

    def update(self, t, u, x, xd, p):
        return np.broadcast_to(lift(u[0], xd.ndim), xd.shape).astype(np.float64)


# ----------------------------------------------------------------------------------------------


class _ZOHParams(ParamsModel):
    sample_time: SampleTime = Field(INHERIT, description=_TS_DOC)


@register
class ZeroOrderHold(_Sampled):
    """Sample and hold: ``out(t) = in(t_k)`` for ``t_k <= t < t_k + Ts``, t_k the sample hits.

    Stateless: the engine computes ``out = in`` only at the hits and holds it in between.
    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, same shape).
    Units: out has the unit of in; sample_time in seconds.
    """

    family = "discrete"
    unit_from_inputs = ("in",)
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _ZOHParams

    def output(self, t, u, x, xd, p):
        # A copy, so the held value cannot change when the upstream buffer does.
        return u[0].copy()


# ----------------------------------------------------------------------------------------------


class _DIntParams(ParamsModel):
    sample_time: SampleTime = Field(INHERIT, description=_TS_DOC)
    gain: ScalarOrVector = Field(1.0, description="gain K (scalar or vector) [output unit / (input unit s)]")
    initial: ScalarOrVector = Field(0.0, description="initial state x[0] (scalar or vector) [output unit]")


@register
class DiscreteIntegrator(_Sampled):
    """Forward-Euler discrete integrator: ``out[k] = x[k]``, ``x[k+1] = x[k] + gain * Ts * in[k]``.

    ``x[0] = initial``; Ts is sample_time, or the base step dt when sample_time is -1. Like
    Simulink's forward-Euler Discrete-Time Integrator, out does not read the current input.
    Ports: ``in`` (float, scalar or vector; no feedthrough) -> ``out`` (float, broadcast of
    ``in``, ``gain`` and ``initial``). Units: out has the unit of gain times in times seconds.
    """

    family = "discrete"
    inputs = (Port("in", feedthrough=False),)
    outputs = (Port("out"),)
    Params = _DIntParams
    broadcast_params = ("gain", "initial")
    runtime_params = ("gain",)  # _Sampled.bind sets Ts only

    def fallback_shapes(self):
        return [broadcast(self.param_shape("gain"), self.param_shape("initial"))]

    def dstate_shape(self, p):
        return p.out_shapes[0]

    def initial_dstate(self, p):
        return p.initial

    def output(self, t, u, x, xd, p):
        return xd

    def update(self, t, u, x, xd, p):
        return xd + (p.gain * p.Ts) * lift(u[0], xd.ndim)


# ----------------------------------------------------------------------------------------------


class _RateLimiterParams(ParamsModel):
    sample_time: SampleTime = Field(INHERIT, description=_TS_DOC)
    rising: Annotated[ScalarOrVector, Bounds(ge=0, finite=False)] = Field(
        1.0, description="largest rate of increase R >= 0, inf for none (scalar or vector) [unit of in/s]")
    falling: Annotated[ScalarOrVector, Bounds(le=0, finite=False)] = Field(
        -1.0, description="largest rate of decrease F <= 0, -inf for none (scalar or vector) [unit of in/s]")
    initial: ScalarOrVector = Field(0.0, description="the output the first sample starts from, x[0] [unit of in]")


@register
class RateLimiter(_Sampled):
    """Limit how fast a signal may change:
    ``out[k] = x[k] + clip(in[k] - x[k], falling * Ts, rising * Ts)``, ``x[k+1] = out[k]``, ``x[0] = initial``.

    The output follows ``in`` but rises by at most ``rising * Ts`` and falls by at most
    ``-falling * Ts`` per sample (elementwise), as Simulink's Rate Limiter does at a fixed step;
    Ts is sample_time, or the base step dt when sample_time is -1. The first sample starts from
    ``initial``: a step of the input becomes a ramp of slope ``rising`` (or ``falling``) that
    ends exactly on the new value (within the limits, out is in). ``rising = inf`` (``falling = -inf``) leaves that direction
    unlimited. Ports: ``in`` (float, scalar or vector) -> ``out`` (float, broadcast of ``in``,
    ``rising``, ``falling`` and ``initial``). Units: out has the unit of in; rising and falling
    in that unit per second; sample_time in seconds.
    """

    family = "discrete"
    unit_from_inputs = ("in",)
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _RateLimiterParams
    broadcast_params = ("rising", "falling", "initial")
    runtime_params = ("rising", "falling")  # _Sampled.bind sets Ts only

    def dstate_shape(self, p):
        return p.out_shapes[0]

    def initial_dstate(self, p):
        return p.initial

    def output(self, t, u, x, xd, p):
        target = lift(u[0], xd.ndim)
        up, down = p.rising * p.Ts, p.falling * p.Ts
        change = target - xd
        # within the limits out is in itself (x + (in - x) may round off it)
        return np.where(change > up, xd + up, np.where(change < down, xd + down, target)).astype(np.float64)

    def update(self, t, u, x, xd, p):
        return self.output(t, u, x, xd, p)


class _TrackHoldParams(ParamsModel):
    initial: ScalarOrVector = Field(0.0, description="value held until `track` is first true [unit of in]")


@register
class TrackHold(Block):
    """Track while a condition holds, hold the last tracked value otherwise:
    ``out = in`` while ``track`` is true, else the value of ``out`` at the last step.

    Ports: ``in`` (float, scalar or vector), ``track`` (bool, scalar or the shape of ``in``)
    -> ``out`` (float, broadcast of ``in`` and ``initial``). Before ``track`` is first true
    the output is ``initial``. The held value is a discrete state updated once per step
    (at t_k), so within a step ``out`` follows ``in`` at every solver stage while tracking.
    Units: those of ``in``. Used for the paper's position hold: x_d, y_d latch where the
    stick is released.
    """

    family = "discrete"
    unit_from_inputs = ("in",)
    inputs = (Port("in"), Port("track", dtype="bool"))
    outputs = (Port("out"),)
    Params = _TrackHoldParams

    def infer_shapes(self, in_shapes):
        if in_shapes[0] is None:
            return [None]
        try:
            out = broadcast(in_shapes[0], self.param_shape("initial"))
        except ValueError:
            raise ShapeError(f"in is a {in_shapes[0]} signal but initial has shape "
                             f"{self.param_shape('initial')}", port="in") from None
        if in_shapes[1] is not None and in_shapes[1] not in ((), out):
            raise ShapeError(f"track must be a scalar or have the shape {out} of in", port="track")
        return [out]

    def dstate_shape(self, p):
        return p.out_shapes[0]

    def initial_dstate(self, p):
        return p.initial

    def output(self, t, u, x, xd, p):
        return np.where(lift(u[1], xd.ndim), lift(u[0], xd.ndim), xd).astype(np.float64)

    def update(self, t, u, x, xd, p):
        return self.output(t, u, x, xd, p)
