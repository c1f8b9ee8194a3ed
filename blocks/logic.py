"""Logic blocks: Compare, Logic, Switch.

Comparisons turn float signals into bool signals, Logic combines bool signals and
Switch picks between two float signals with a bool one. All work elementwise; a
scalar input is broadcast against vector inputs.
"""
from __future__ import annotations

from functools import reduce
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import BeforeValidator, Field, WithJsonSchema, model_validator

from blockrun.engine import Block, ParamsModel, Port, PortCount, register
from blockrun.engine.model.params import NUMERIC, _num_schema, _reject_bool, field_error


def _aligned(arrays, out_shape):
    """Give scalar signals (N,) a trailing axis (N, 1) so they broadcast against (N, n)."""
    if not out_shape:
        return arrays
    return [a if a.ndim > 1 else a[:, None] for a in arrays]


_COMPARE = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
            "==": np.equal, "!=": np.not_equal}


#: An optional Scalar that stays numeric (``Optional[Scalar]`` would hide the numeric marker
#: inside the Union), so a batch may sweep it; None means "not given".
OptionalScalar = Annotated[Optional[float], BeforeValidator(_reject_bool), NUMERIC,
                           WithJsonSchema({"anyOf": [_num_schema, {"type": "null"}]})]


class _CompareParams(ParamsModel):
    op: Literal["<", "<=", ">", ">=", "==", "!="] = Field(">", description="comparison operator")
    constant: OptionalScalar = Field(
        None, description="compare the single input `in` with this value; leave out to compare "
                          "two inputs `in1` and `in2` [input unit]")


@register
class Compare(Block):
    """Compare elementwise: ``out = in op constant`` (with `constant`) or ``out = in1 op in2``.

    ``op`` is one of ``< <= > >= == !=`` (exact float comparison: ``==`` on computed values
    is rarely what you want). `constant` is numeric: it may vary across batch instances.
    Ports: ``in`` (float, scalar or vector) when `constant` is given, otherwise ``in1``,
    ``in2`` (float, scalar or vector) -> ``out`` (bool, the broadcast of the inputs).
    Units: the inputs and `constant` share a unit; out has none.
    """

    family = "logic"
    inputs = (Port("in1"), Port("in2"))
    outputs = (Port("out", dtype="bool"),)
    Params = _CompareParams

    def __init__(self, params):
        super().__init__(params)
        self.op = _COMPARE[params.op]

    def input_ports(self):
        return (Port("in"),) if self.params.constant is not None else type(self).inputs

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        if self.params.constant is not None and shapes.outputs[0]:
            p.constant = p.constant[:, None]  # (N,) against a vector input (N, n)
        return p

    def output(self, t, u, x, xd, p):
        if self.params.constant is not None:
            return self.op(u[0], p.constant)
        return self.op(*_aligned(u, p.out_shapes[0]))


_LOGIC = {"and": np.logical_and, "or": np.logical_or, "xor": np.logical_xor}


class _LogicParams(ParamsModel):
    op: Literal["and", "or", "xor", "not"] = Field("and", description="logical operator")
    n: PortCount = Field(2, description="number of inputs (at least 2); 'not' has exactly one input")

    @model_validator(mode="after")
    def _check(self):
        if self.op == "not":
            if "n" in self.model_fields_set and self.n != 1:
                raise field_error(self, "n", f"op 'not' has exactly one input 'in', got n = {self.n}: leave n out")
        elif self.n < 2:
            raise field_error(self, "n", f"op '{self.op}' needs n >= 2 inputs, got n = {self.n}")
        return self


@register
class Logic(Block):
    """Combine bool signals elementwise: ``out = in1 op in2 op ... op in_n``, or ``out = not in``.

    ``and``: all true; ``or``: any true; ``xor``: an odd number true (for n = 2: exactly one).
    Ports: ``in1`` ... ``in<n>`` (bool, scalar or vector), or the single ``in`` for ``not``
    -> ``out`` (bool, the broadcast of the inputs). No units.
    """

    family = "logic"
    inputs = (Port("in1", dtype="bool"), Port("in2", dtype="bool"))
    outputs = (Port("out", dtype="bool"),)
    Params = _LogicParams

    def __init__(self, params):
        super().__init__(params)
        self.op = _LOGIC.get(params.op)

    def input_ports(self):
        if self.params.op == "not":
            return (Port("in", dtype="bool"),)
        return tuple(Port(f"in{i}", dtype="bool") for i in range(1, self.params.n + 1))

    def output(self, t, u, x, xd, p):
        if self.op is None:
            return np.logical_not(u[0])
        return reduce(self.op, _aligned(u, p.out_shapes[0]))


@register
class Switch(Block):
    """Pick between two signals: ``out = on_true if condition else on_false``, elementwise.

    Ports: ``on_true`` (float), ``condition`` (bool), ``on_false`` (float), each scalar or
    vector -> ``out`` (float, the broadcast of the three). Units: those of on_true/on_false.
    Both inputs are computed every step; only the choice depends on ``condition``.
    """

    family = "logic"
    unit_from_inputs = ("on_true", "on_false")
    inputs = (Port("on_true"), Port("condition", dtype="bool"), Port("on_false"))
    outputs = (Port("out"),)

    def output(self, t, u, x, xd, p):
        on_true, condition, on_false = _aligned(u, p.out_shapes[0])
        return np.where(condition, on_true, on_false)
