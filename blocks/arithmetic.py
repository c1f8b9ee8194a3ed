"""Arithmetic blocks: Sum, Gain, Product, Abs, Sign, Sqrt, Power, MinMax, Saturation, DeadZone, Bias."""
from __future__ import annotations

import numpy as np
from pydantic import Field

from blockrun.engine import Array, Block, ParamsModel, Port, register


class _GainParams(ParamsModel):
    gain: Array = Field(1.0, description="gain (scalar, or a vector of the input's length) [output unit / input unit]")


@register
class Gain(Block):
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
        return p.gain * u[0]
