"""Blocks the engine itself understands: `Inport`, `Outport` and `Subsystem`.

At the top level, `Inport` and `Outport` are the host's inputs and outputs
(``Simulation.set_input`` / ``Simulation.output``). Inside a subsystem they are
its interface and vanish when the diagram is flattened.
"""
from __future__ import annotations

from typing import Any, Literal, Union

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..base import limits
from .block import Block, Port
from .params import Array, ParamsModel, field_error


class _InportParams(ParamsModel):
    shape: list[int] = Field(default_factory=list,
                             description="[] for a scalar, [n] for a vector of n; inside a subsystem, "
                                         "[] accepts any shape unless 'value' says otherwise")
    dtype: Literal["float", "bool", "int"] = Field("float", description="signal type")
    value: Array = Field(0.0, description="value until the host sets one (top level only) [signal unit]")

    @field_validator("shape")
    @classmethod
    def _shape(cls, shape: list[int]) -> list[int]:
        if len(shape) > 1 or any(n < 1 for n in shape):
            raise ValueError(f"expected [] (a scalar) or [n] with n >= 1 (a vector), got {shape}")
        if shape and shape[0] > limits.get("signal_size"):
            raise limits.LimitExceeded(f"a vector of {shape[0]:,} elements is more than "
                                       f"{limits.get('signal_size'):,}", "signal_size")
        return shape

    @model_validator(mode="after")
    def _value_fits(self) -> "_InportParams":
        value = np.asarray(self.value, dtype=float)
        if value.ndim > 1 or (value.ndim == 1 and tuple(value.shape) != tuple(self.shape)):
            raise field_error(self, "value", f"value has shape {list(value.shape)}, which does not fit "
                                             f"shape {self.shape}: give a number or {self.shape or 'a number'}")
        return self


class Inport(Block):
    """Input of a diagram: a value set by the embedding host (top level) or the signal
    wired to the subsystem's input port of the same name (inside a subsystem).

    Output ``out`` has the declared `shape` and `dtype`; units are whatever the host supplies.
    """

    family = "ports"
    structural = True
    outputs = (Port("out", dtype="any"),)
    Params = _InportParams
    holds_within_step = True  # the host changes it between steps, never inside one

    def infer_shapes(self, in_shapes):
        return [tuple(self.params.shape)]

    def host_input(self):
        return Port("value", dtype=self.params.dtype, shape=tuple(self.params.shape))

    def host_default(self, p):
        return p.value

    def output(self, t, u, x, xd, p):
        return u[0]


class Outport(Block):
    """Output of a diagram: the host reads ``in`` through ``Simulation.output(name)``
    (top level); inside a subsystem it is the subsystem's output port of the same name."""

    family = "ports"
    structural = True
    inputs = (Port("in", dtype="any"),)

    def infer_shapes(self, in_shapes):
        return []

    def output(self, t, u, x, xd, p):
        return ()


class _SubsystemParams(ParamsModel):
    diagram: Union[str, dict[str, Any]] = Field(
        ..., description="path of the sub-diagram (relative to this file), or the diagram inline")
    params: dict[str, Any] = Field(default_factory=dict,
                                   description="overrides of the sub-diagram's params, evaluated here")


class Subsystem(Block):
    """A diagram inside a diagram: its `Inport` blocks become this block's input
    ports and its `Outport` blocks its output ports (by name, in order). Signals inside
    are referred to as ``sub.block.port``; `params` override the sub-diagram's own."""

    family = "ports"
    structural = True
    Params = _SubsystemParams


# the engine's own block types, registered by the registry before any library (it imports this module)
STRUCTURAL = (Inport, Outport, Subsystem)
