"""Trigonometric blocks: Sin, Cos, Tan, Asin, Acos, Atan, Atan2.

Angles are in radians. Every block works elementwise on scalar or vector signals.
Asin and Acos of a value outside [-1, 1] give NaN (numpy's result), which the engine
reports as a runtime fault: inputs are never clipped silently. Put a `Saturation` in
front when values a hair outside [-1, 1] (rounding) are expected.
"""
from __future__ import annotations

import numpy as np

from blockrun.engine import Block, Port, register


class _Unary(Block):
    """Base of the one-input trigonometric blocks: ``out = f(in)`` elementwise."""

    family = "trigonometric"
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    #: the function's name for the fused code (`Emitter.f`): math.* in scalar mode, numpy's in batch
    fused_name = ""

    def emit_output(self, e, p):
        # math.sin/cos agree with numpy bitwise; math.tan/asin/acos/atan may differ by an ulp
        f = e.f(self.fused_name)
        e.out(0, [f"{f}({c})" for c in e.u(0)])


@register
class Sin(_Unary):
    """Sine: ``out = sin(in)``.

    Ports: ``in`` (float, scalar or vector) [rad] -> ``out`` (float, same shape) [1].
    """

    fused_name = "sin"

    def output(self, t, u, x, xd, p):
        return np.sin(u[0])


@register
class Cos(_Unary):
    """Cosine: ``out = cos(in)``.

    Ports: ``in`` (float, scalar or vector) [rad] -> ``out`` (float, same shape) [1].
    """

    fused_name = "cos"

    def output(self, t, u, x, xd, p):
        return np.cos(u[0])


@register
class Tan(_Unary):
    """Tangent: ``out = tan(in)``.

    Ports: ``in`` (float, scalar or vector) [rad] -> ``out`` (float, same shape) [1].
    Near ``pi/2 + k*pi`` the output is very large (finite in floating point).
    """

    fused_name = "tan"

    def output(self, t, u, x, xd, p):
        return np.tan(u[0])


@register
class Asin(_Unary):
    """Arcsine: ``out = asin(in)``, in [-pi/2, pi/2].

    Ports: ``in`` (float, scalar or vector) [1] -> ``out`` (float, same shape) [rad].
    An input outside [-1, 1] gives NaN (a runtime fault), never a silent clip.
    """

    fused_name = "asin"

    def output(self, t, u, x, xd, p):
        return np.arcsin(u[0])


@register
class Acos(_Unary):
    """Arccosine: ``out = acos(in)``, in [0, pi].

    Ports: ``in`` (float, scalar or vector) [1] -> ``out`` (float, same shape) [rad].
    An input outside [-1, 1] gives NaN (a runtime fault), never a silent clip.
    """

    fused_name = "acos"

    def output(self, t, u, x, xd, p):
        return np.arccos(u[0])


@register
class Atan(_Unary):
    """Arctangent: ``out = atan(in)``, in (-pi/2, pi/2).

    Ports: ``in`` (float, scalar or vector) [1] -> ``out`` (float, same shape) [rad].
    """

    fused_name = "atan"

    def output(self, t, u, x, xd, p):
        return np.arctan(u[0])


@register
class Atan2(Block):
    """Four-quadrant arctangent: ``out = atan2(y, x)``, the angle of the point (x, y), in (-pi, pi].

    Ports: ``y`` (float, scalar or vector), ``x`` (float, scalar or vector) -> ``out``
    (float, the broadcast of ``y`` and ``x``) [rad]. ``y`` and ``x`` share a unit.
    ``atan2(0, 0) = 0``; ``atan2(+0, -1) = pi`` (numpy's and C's conventions).
    """

    family = "trigonometric"
    inputs = (Port("y"), Port("x"))
    outputs = (Port("out"),)

    def output(self, t, u, x, xd, p):
        y, xx = u
        if y.ndim != xx.ndim:  # a scalar (N,) against a vector (N, n): align on the batch axis
            y, xx = (y[:, None], xx) if y.ndim < xx.ndim else (y, xx[:, None])
        return np.arctan2(y, xx)

    def emit_output(self, e, p):
        y, x = e.u(0), e.u(1)
        f = e.f("atan2")
        e.out(0, [f"{f}({y[j % len(y)]}, {x[j % len(x)]})" for j in range(max(len(y), len(x)))])
