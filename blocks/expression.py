"""The Expression block: a formula over named inputs, in the restricted expression language."""
from __future__ import annotations

import ast
from typing import Any, Optional

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator
from pydantic.json_schema import SkipJsonSchema

from blockrun.engine import Block, ParamsModel, Port, ShapeError, Vector, broadcast, lift, register
from blockrun.engine.base import expr as _expr
from blockrun.engine.model.params import field_error, refuse_computed
from blockrun.engine.plan.tracegen import probe


def _names_in_order(e: _expr.Expr) -> list[str]:
    """Free names of an expression (not functions or constants) in order of first appearance."""
    found = sorted(((n.lineno, n.col_offset), n.id) for n in ast.walk(e.tree) if isinstance(n, ast.Name))
    out: list[str] = []
    for _, name in found:
        if name in e.names and name not in out:
            out.append(name)
    return out


class _ExpressionParams(ParamsModel):
    expression: str = Field(..., description="formula over the input names and the diagram's params, "
                                             "e.g. 'm * (g + a3) / (cos(phi) * cos(theta))'")
    ports: Optional[list[str]] = Field(
        None, description="input port names in order; default: the names in the expression that "
                          "are not params, in order of appearance")
    # Filled in by the validator from the diagram's params; not written by users.
    constant_names: SkipJsonSchema[list[str]] = Field(default_factory=list, exclude=True)
    constant_values: SkipJsonSchema[Vector] = Field(default_factory=list, exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _bind_params(cls, data: Any, info: ValidationInfo) -> Any:
        if not isinstance(data, dict):
            return data
        refuse_computed(cls, data, ("constant_names", "constant_values"), "the diagram's params")
        text = data.get("expression")
        if not isinstance(text, str):
            return data
        try:
            parsed = _expr.parse(text)
        except _expr.ExprError:
            return data  # reported, with its place, by the field validator below
        scope = (info.context or {}).get("scope")
        ports = data.get("ports")
        names = _names_in_order(parsed)
        if ports is not None:
            if not isinstance(ports, list) or not all(isinstance(p, str) for p in ports):
                raise field_error(cls, "ports", "ports must be a list of names")
            unknown_ports = [p for p in ports if p not in names]
            if unknown_ports:
                raise field_error(cls, "ports", f"port '{unknown_ports[0]}' does not appear in the expression")
            const = [n for n in names if n not in ports]
        else:
            const = [n for n in names if scope is not None and n in scope.raw]
        values = []
        for n in const:
            if scope is None or n not in scope.raw:  # only with ports given: else n would be a port
                raise field_error(cls, "ports", f"'{n}' is neither an input port nor a param of the diagram")
            v = np.asarray(scope.get(n), dtype=float)
            if v.ndim:
                raise field_error(cls, "expression", f"param '{n}' is a vector; Expression blocks take "
                                                     "scalar params")
            values.append(float(v))
        return dict(data, constant_names=const, constant_values=values)

    @field_validator("expression")
    @classmethod
    def _check_expression(cls, text: str) -> str:
        try:
            _expr.parse(text)
        except _expr.ExprError as exc:
            raise ValueError(exc.message + (f" ({exc.hint})" if exc.hint else "")) from None
        return text


@register
class Expression(Block):
    """A formula over named inputs: ``out = f(in_a, in_b, ...)``, evaluated elementwise.

    The formula uses the restricted expression language of params (numbers, names,
    ``+ - * / ** %``, comparisons, ``a if c else b``, and the functions sin cos tan asin
    acos atan atan2 sqrt exp log abs min max deg rpm, ...); it is checked when the diagram
    is loaded and is never passed to ``eval``. Names that are diagram params are constants
    (bound at compile time, sweepable); the other names are the input ports, in order of
    first appearance (or as listed in `ports`).

    Ports: one float input per port name (scalar or vector; scalars broadcast) -> ``out``
    (float, the broadcast shape). Units: whatever the formula makes of its inputs'.
    Domain errors (sqrt of a negative, division by zero) give NaN or Inf, which the engine
    reports as a runtime fault naming this block.
    """

    example = {"expression": "k * a + b"}

    family = "expression"
    outputs = (Port("out"),)
    Params = _ExpressionParams

    def __init__(self, params: _ExpressionParams) -> None:
        super().__init__(params)
        self._expr = _expr.parse(params.expression)
        names = _names_in_order(self._expr)
        self._port_names = tuple(params.ports if params.ports is not None
                                 else [n for n in names if n not in params.constant_names])

    def input_ports(self):
        return tuple(Port(n) for n in self._port_names)

    def infer_shapes(self, in_shapes):
        if any(s is None for s in in_shapes):
            return [None]
        try:
            return [broadcast(*in_shapes)]
        except ValueError:
            desc = ", ".join(f"{n}: {s}" for n, s in zip(self._port_names, in_shapes))
            raise ShapeError(f"input shapes do not match ({desc})", port=self._port_names[0]) from None

    def untraced_reason(self, p):
        trouble = probe(self, p)
        return f"the formula computes what generated code does not reproduce ({trouble})" if trouble else ""

    def output(self, t, u, x, xd, p):
        nd = len(p.out_shapes[0]) + 1
        env = {n: lift(v, nd) for n, v in zip(self._port_names, u)}
        for j, n in enumerate(self.params.constant_names):
            env[n] = lift(p.constant_values[:, j], nd)
        out = self._expr(env).astype(np.float64)
        return np.broadcast_to(out, (p.batch_size, *p.out_shapes[0])).copy() if out.shape != (
            p.batch_size, *p.out_shapes[0]) else out
