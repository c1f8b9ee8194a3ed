"""Arithmetic blocks: Sum, Gain, Product, Abs, Sign, Sqrt, Power, MinMax, Saturation, DeadZone, Bias.

All are elementwise on float signals. A port is a scalar or a vector; scalars (inputs
and params) broadcast against vectors, and vectors must all have the same length.
Numeric faults are not hidden: a division by zero gives ``inf``, a square root of a
negative number ``nan``, and the engine reports them as runtime faults.
"""
from __future__ import annotations

from functools import reduce
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from blockrun.engine import Block, ParamsModel, Port, PortCount, Scalar, ScalarOrVector, ShapeError, lift, ops, register
from blockrun.engine.model.params import check_port_count, field_error
from blockrun.engine.model.block import shape_text


def _numbered(prefix: str, count: int) -> tuple[Port, ...]:
    return tuple(Port(f"{prefix}{i + 1}") for i in range(count))


def _collapse(a: np.ndarray) -> np.ndarray:
    """View a scalar ``(N,)`` or vector ``(N, n)`` batch as ``(N, n)`` (n = 1 for a scalar)."""
    return a.reshape(a.shape[0], -1)


class _Elementwise(Block):
    """Base of the elementwise blocks: the output shape is the broadcast of the inputs and
    the `broadcast_params`; a mismatch names the offending port."""

    def infer_shapes(self, in_shapes):
        if any(s is None for s in in_shapes):
            return [None]
        ports = [p.name for p in self.input_ports()]
        items = [(n, s, True) for n, s in zip(ports, in_shapes)]
        items += [(f"param '{n}'", self.param_shape(n), False) for n in self.broadcast_params]
        out, first, first_port = (), "", ports[0] if ports else ""
        for name, shape, is_port in items:
            if len(shape) > 1:
                raise ShapeError(f"{name} is an {shape_text(shape)}; expected a scalar or a vector",
                                 name if is_port else first_port)
            if shape == () or shape == out:
                continue
            if out == ():
                out, first = shape, name
                first_port = name if is_port else first_port
                continue
            raise ShapeError(f"{name} is a {shape_text(shape)} but {first} is a {shape_text(out)}",
                             name if is_port else first_port,
                             "give every vector input and vector param the same length, or use scalars")
        return [out]


# ------------------------------------------------------------------------------------------------


class _SumParams(ParamsModel):
    signs: str = Field("++", description="one '+' or '-' per input, e.g. '+-' for in1 - in2 [-]")

    @field_validator("signs")
    @classmethod
    def _check(cls, v: str) -> str:
        if not v or set(v) - {"+", "-"}:
            raise ValueError(f"signs must be a non-empty string of '+' and '-' (one per input), got {v!r}")
        check_port_count(len(v), "the number of signs")
        return v


@register
class Sum(_Elementwise):
    """Add and subtract inputs: ``out = s1*in1 + s2*in2 + ... + sN*inN`` with ``s_i = ±1`` from `signs`.

    Ports: ``in1``..``inN`` (float, scalar or vector; N = len(signs)) -> ``out`` (float,
    their broadcast). With a single sign (``"+"`` or ``"-"``) the one input ``in1`` is
    summed over its elements, as in Simulink: ``out = ±sum_j in1[j]`` (scalar; a scalar
    input passes through, times the sign).
    Units: all inputs and the output share one unit.
    """

    family = "arithmetic"
    unit_from_inputs = ("*",)
    outputs = (Port("out"),)
    Params = _SumParams

    def input_ports(self):
        return _numbered("in", len(self.params.signs))

    def infer_shapes(self, in_shapes):
        if len(self.params.signs) == 1:
            return [()]
        return super().infer_shapes(in_shapes)

    def output(self, t, u, x, xd, p):
        signs = p.signs
        if len(signs) == 1:
            total = _collapse(u[0]).sum(axis=1)
            return total if signs == "+" else -total
        nd = max(v.ndim for v in u)
        out = lift(u[0], nd) if signs[0] == "+" else -lift(u[0], nd)
        for s, v in zip(signs[1:], u[1:]):
            out = out + lift(v, nd) if s == "+" else out - lift(v, nd)
        return out


class _GainParams(ParamsModel):
    gain: ScalarOrVector = Field(1.0, description="gain (scalar, or a vector of the input's length) "
                                                  "[output unit / input unit]")


@register
class Gain(_Elementwise):
    """Multiply by a constant: ``out = gain * in`` (elementwise).

    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, broadcast of ``in`` and ``gain``).
    Units: out has the unit of in times the unit of gain.
    """

    family = "arithmetic"
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _GainParams
    broadcast_params = ("gain",)

    def output(self, t, u, x, xd, p):
        return p.gain * lift(u[0], p.gain.ndim)


class _ProductParams(ParamsModel):
    ops: str = Field("**", description="one '*' (multiply) or '/' (divide) per input, e.g. '*/' for in1 / in2 [-]")

    @field_validator("ops")
    @classmethod
    def _check(cls, v: str) -> str:
        if not v or set(v) - {"*", "/"}:
            raise ValueError(f"ops must be a non-empty string of '*' and '/' (one per input), got {v!r}")
        check_port_count(len(v), "the number of ops")
        return v


@register
class Product(_Elementwise):
    """Multiply and divide inputs: ``out = in1 op2 in2 op3 ... opN inN`` (elementwise), where a
    leading ``'/'`` means ``1 / in1``; e.g. ``ops="*/"`` gives ``in1 / in2``, ``"/*"`` gives ``in2 / in1``.

    Ports: ``in1``..``inN`` (float, scalar or vector; N = len(ops)) -> ``out`` (float, their
    broadcast). With a single op the one input ``in1`` is multiplied over its elements, as in
    Simulink: ``out = prod_j in1[j]`` for ``"*"``, ``1 / prod_j in1[j]`` for ``"/"`` (scalar).
    Division by zero gives ``±inf`` (or ``nan`` for 0/0), reported by the engine as a runtime fault.
    Units: the product and quotient of the input units.
    """

    family = "arithmetic"
    outputs = (Port("out"),)
    Params = _ProductParams

    def input_ports(self):
        return _numbered("in", len(self.params.ops))

    def infer_shapes(self, in_shapes):
        if len(self.params.ops) == 1:
            return [()]
        return super().infer_shapes(in_shapes)

    def output(self, t, u, x, xd, p):
        ops = p.ops
        if len(ops) == 1:
            prod = _collapse(u[0]).prod(axis=1)
            return prod if ops == "*" else 1.0 / prod
        nd = max(v.ndim for v in u)
        first = lift(u[0], nd)
        out = first if ops[0] == "*" else 1.0 / first
        for op, v in zip(ops[1:], u[1:]):
            out = out * lift(v, nd) if op == "*" else out / lift(v, nd)
        return out


class _NoParams(ParamsModel):
    pass


@register
class Abs(_Elementwise):
    """Absolute value: ``out = |in|`` (elementwise).

    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, same shape). Units: those of ``in``.
    """

    family = "arithmetic"
    unit_from_inputs = ("*",)
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _NoParams

    def output(self, t, u, x, xd, p):
        return np.abs(u[0])


@register
class Sign(_Elementwise):
    """Signum: ``out = -1 if in < 0, 0 if in == 0, +1 if in > 0`` (elementwise; nan stays nan).

    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, same shape). Units: dimensionless.
    """

    family = "arithmetic"
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _NoParams

    def output(self, t, u, x, xd, p):
        return np.sign(u[0])


@register
class Sqrt(_Elementwise):
    """Square root: ``out = sqrt(in)`` (elementwise).

    A negative input gives ``nan``, which the engine reports as a runtime fault (no silent
    clipping). To clip visibly, put a ``Saturation`` with ``lower: 0`` (and a large ``upper``)
    before it.
    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, same shape).
    Units: the square root of the unit of ``in``.
    """

    family = "arithmetic"
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _NoParams

    def output(self, t, u, x, xd, p):
        return np.sqrt(u[0])


class _PowerParams(ParamsModel):
    exponent: Scalar = Field(2.0, description="exponent [-]")


@register
class Power(_Elementwise):
    """Raise to a constant power: ``out = in ** exponent`` (elementwise).

    A negative input with a non-integer exponent gives ``nan``, and ``0 ** negative`` gives
    ``inf``; the engine reports both as runtime faults.
    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, same shape).
    Units: the unit of ``in`` to the power ``exponent``.
    """

    family = "arithmetic"
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _PowerParams
    broadcast_params = ("exponent",)
    max_ulps = 1
    ulps_reason = ("numpy's power loop rounds differently from the C library's pow (or x * x) that "
                   "scalar code and numba use, by an ulp in about 5% of cases")

    def output(self, t, u, x, xd, p):
        return np.power(lift(u[0], p.exponent.ndim), p.exponent)


class _MinMaxParams(ParamsModel):
    function: Literal["min", "max"] = Field("min", description="'min' or 'max' [-]")
    n: PortCount = Field(2, description="number of inputs; 1 reduces the elements of a single vector input [-]")

    @field_validator("n")
    @classmethod
    def _check(cls, v: int) -> int:
        if v < 1:
            raise ValueError(f"n must be an integer >= 1 (the number of inputs), got {v}")
        return v


@register
class MinMax(_Elementwise):
    """Minimum or maximum: ``out = min(in1, ..., in_n)`` (or ``max``), elementwise across inputs.

    Ports: with ``n >= 2``, ``in1``..``in_n`` (float, scalar or vector) -> ``out`` (float, their
    broadcast). With ``n == 1``, ``in`` (float, scalar or vector) -> ``out`` (float, scalar): the
    min/max over the elements of ``in``. A nan input gives a nan output.
    Units: all inputs and the output share one unit.
    """

    family = "arithmetic"
    unit_from_inputs = ("*",)
    outputs = (Port("out"),)
    Params = _MinMaxParams

    def input_ports(self):
        return (Port("in"),) if self.params.n == 1 else _numbered("in", self.params.n)

    def infer_shapes(self, in_shapes):
        if self.params.n == 1:
            return [()]
        return super().infer_shapes(in_shapes)

    def output(self, t, u, x, xd, p):
        is_min = p.function == "min"
        if len(u) == 1:
            v = _collapse(u[0])
            return v.min(axis=1) if is_min else v.max(axis=1)
        nd = max(v.ndim for v in u)
        return reduce(np.minimum if is_min else np.maximum, [lift(v, nd) for v in u])


def _check_bounds(p) -> None:
    """lower <= upper, elementwise and of the same length; the error names `upper` unless
    only `lower` was given."""
    lower, upper = p.lower, p.upper
    blame = "lower" if p.model_fields_set & {"lower", "upper"} == {"lower"} else "upper"
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lo.ndim == hi.ndim == 1 and lo.shape != hi.shape:
        raise field_error(p, blame, f"lower has {lo.shape[0]} elements but upper has {hi.shape[0]}: "
                                    "give them the same length, or use a scalar")
    if not np.all(lo <= hi):
        raise field_error(p, blame, f"expected lower <= upper (elementwise), got lower={lower!r}, "
                                    f"upper={upper!r}")


class _SaturationParams(ParamsModel):
    lower: ScalarOrVector = Field(-1.0, description="lower limit (scalar or vector) [unit of in]")
    upper: ScalarOrVector = Field(1.0, description="upper limit (scalar or vector), >= lower [unit of in]")

    @model_validator(mode="after")
    def _check(self):
        _check_bounds(self)
        return self


@register
class Saturation(_Elementwise):
    """Clip to limits: ``out = min(max(in, lower), upper)`` (elementwise, ``lower <= upper``).

    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, broadcast of ``in``, ``lower``, ``upper``).
    Units: ``lower``, ``upper`` and ``out`` have the unit of ``in``.
    """

    family = "arithmetic"
    unit_from_inputs = ("*",)
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _SaturationParams
    broadcast_params = ("lower", "upper")

    def output(self, t, u, x, xd, p):
        return np.clip(lift(u[0], p.lower.ndim), p.lower, p.upper)


class _DeadZoneParams(ParamsModel):
    lower: ScalarOrVector = Field(-0.5, description="start of the dead zone (scalar or vector) [unit of in]")
    upper: ScalarOrVector = Field(0.5, description="end of the dead zone (scalar or vector), >= lower "
                                                   "[unit of in]")

    @model_validator(mode="after")
    def _check(self):
        _check_bounds(self)
        return self


@register
class DeadZone(_Elementwise):
    """Zero output inside a band: ``out = 0`` for ``lower <= in <= upper``, ``in - upper`` above
    it and ``in - lower`` below it (elementwise), i.e. ``out = in - clip(in, lower, upper)``.

    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, broadcast of ``in``, ``lower``, ``upper``).
    Units: ``lower``, ``upper`` and ``out`` have the unit of ``in``.
    """

    family = "arithmetic"
    unit_from_inputs = ("*",)
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _DeadZoneParams
    broadcast_params = ("lower", "upper")

    def output(self, t, u, x, xd, p):
        # in - clip(in) rather than np.where(..., 0.0): a nan input stays nan instead of becoming 0
        v = lift(u[0], p.lower.ndim)
        return v - np.clip(v, p.lower, p.upper)


class _BiasParams(ParamsModel):
    bias: ScalarOrVector = Field(0.0, description="offset added to the input (scalar or vector) [unit of in]")


@register
class Bias(_Elementwise):
    """Add a constant: ``out = in + bias`` (elementwise).

    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, broadcast of ``in`` and ``bias``).
    Units: ``bias`` and ``out`` have the unit of ``in``.
    """

    family = "arithmetic"
    unit_from_inputs = ("*",)
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _BiasParams
    broadcast_params = ("bias",)

    def output(self, t, u, x, xd, p):
        return lift(u[0], p.bias.ndim) + p.bias


@register
class Norm(Block):
    """Euclidean norm of a vector: ``out = sqrt(sum_j in[j]^2)``; of a scalar, ``|in|``.

    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, scalar). Units: those of ``in``.
    """

    family = "arithmetic"
    inputs = (Port("in"),)
    outputs = (Port("out", shape=()),)
    Params = _NoParams

    def output(self, t, u, x, xd, p):
        v = u[0]
        return np.abs(v) if v.ndim == 1 else np.sqrt(ops.dot(v, v))  # in order, on every backend
