"""Block parameter types and the scope that evaluates diagram ``params``.

Numeric block parameters accept a number, a list (of numbers or expressions) or
an expression string; strings are evaluated by :mod:`blockrun.engine.base.expr` in
the scope of the diagram level the block sits in. Field types:

- `Scalar`  a float;                 `Array` a float, a vector or a matrix;
- `Vector`  a list of floats;        `Matrix` a list of rows;
- `Integer`, `Boolean`               structural values (evaluated, never swept).

`Scalar`, `Array`, `Vector` and `Matrix` are *numeric*: the engine binds them to
float arrays with a leading batch axis, and a parameter sweep may vary them.
"""
from __future__ import annotations

import difflib
import re
from typing import Annotated, Any, Mapping, Union, get_args

import numpy as np
from pydantic import (AfterValidator, BaseModel, BeforeValidator, ConfigDict, ValidationError, ValidationInfo,
                      WithJsonSchema)
from pydantic_core import InitErrorDetails, PydanticCustomError

from ..base import expr as _expr
from ..base import limits
from ..base.errors import DiagramError, Location


class NumericMarker:
    """Marks a parameter field as numeric (bound to arrays, sweepable)."""

    def __repr__(self) -> str:
        return "numeric"


NUMERIC = NumericMarker()
_EXPR_SCHEMA = {"type": "string", "description": "expression, e.g. '2 * zeta * w' or 'deg(30)'"}


def _scope(info: ValidationInfo) -> "Scope | None":
    ctx = info.context or {}
    return ctx.get("scope")


def _expression(value: str, info: ValidationInfo) -> Any:
    """The value of the expression string `value` in the validating scope (a numpy value)."""
    scope = _scope(info)
    try:
        return scope.expression_value(value) if scope is not None else _value_without_names(value)
    except _expr.ExprError as exc:  # its hint becomes the located error's hint
        raise PydanticCustomError("value_error", "{message}", {"message": exc.message, "hint": exc.hint}) from None


def _plain(out: Any) -> Any:
    """A numpy result as the list, float or bool a params model holds."""
    if isinstance(out, np.ndarray) and out.ndim > 0:
        return out.tolist()
    if isinstance(out, (np.bool_, bool)):
        return bool(out)
    return float(out)


def _evaluate(value: Any, info: ValidationInfo) -> Any:
    """Evaluate expression strings (also inside lists); numbers pass through."""
    if isinstance(value, str):
        return _plain(_expression(value, info))
    if isinstance(value, list):
        return [_evaluate(v, info) for v in value]
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, (int, float)):
        return value
    return value


def _value_without_names(source: str) -> Any:
    """An expression evaluated outside any diagram (a model validated on its own): names are unknown."""
    parsed = _expr.parse(source)
    if parsed.names:
        raise _expr.ExprError(f"unknown name '{sorted(parsed.names)[0]}'")
    _charge_cost(parsed, {})
    return _expr.evaluate(parsed, {})


def _reject_bool(value: Any, info: ValidationInfo) -> Any:
    """Evaluate a numeric param; refuse booleans and NaN (never a meaningful parameter)."""
    if isinstance(value, str):  # an expression: checked as one array (a broadcast matrix can be large)
        out = _expression(value, info)
        if isinstance(out, np.float64):  # (most params: a number)
            if out != out:
                raise ValueError("expected a number, got NaN")
            return float(out)
        out = np.asarray(out)
        if out.dtype.kind == "b":
            raise ValueError("expected a number, got a boolean")
        if out.dtype.kind == "f" and np.isnan(out).any():
            raise ValueError("expected a number, got NaN")
        return _plain(out)
    value = _evaluate(value, info)

    def check(v: Any) -> None:
        if isinstance(v, bool):
            raise ValueError("expected a number, got a boolean")
        if isinstance(v, float) and v != v:
            raise ValueError("expected a number, got NaN")
        if isinstance(v, list):
            for item in v:
                check(item)
    check(value)
    return value


_num_schema = {"anyOf": [{"type": "number"}, _EXPR_SCHEMA]}
_vec_schema = {"anyOf": [{"type": "array", "items": _num_schema}, _EXPR_SCHEMA]}
_mat_schema = {"anyOf": [{"type": "array", "items": _vec_schema}, _EXPR_SCHEMA]}

Scalar = Annotated[float, BeforeValidator(_reject_bool), NUMERIC, WithJsonSchema(_num_schema)]
Vector = Annotated[list[float], BeforeValidator(_reject_bool), NUMERIC, WithJsonSchema(_vec_schema)]
Matrix = Annotated[list[list[float]], BeforeValidator(_reject_bool), NUMERIC, WithJsonSchema(_mat_schema)]
Array = Annotated[Union[float, list[float], list[list[float]]], BeforeValidator(_reject_bool), NUMERIC,
                  WithJsonSchema({"anyOf": [_num_schema, _vec_schema, _mat_schema]})]
def _scalar_or_vector(value: Any, info: ValidationInfo) -> Any:
    if isinstance(value, list):
        if not value:
            raise ValueError(f"{info.field_name} must be a number or a non-empty list of numbers, got []")
        if any(isinstance(v, list) for v in value):
            raise ValueError(f"{info.field_name} must be a number or a list of numbers (a vector), not a matrix")
    return value


#: A numeric param with one value per element of a signal: a number or a non-empty vector, never
#: a matrix (signals are scalars or vectors).
ScalarOrVector = Annotated[Array, AfterValidator(_scalar_or_vector)]
Integer = Annotated[int, BeforeValidator(_evaluate),
                    WithJsonSchema({"anyOf": [{"type": "integer"}, _EXPR_SCHEMA]})]
Boolean = Annotated[bool, BeforeValidator(_evaluate), WithJsonSchema({"type": "boolean"})]

def check_port_count(n: int, what: str = "the number of ports") -> int:
    """Raise ValueError unless 1 <= n <= the `ports` limit (guards against a huge n eating memory)."""
    if n < 1:
        raise ValueError(f"{what} must be at least 1, got {n}")
    if n > limits.get("ports"):
        raise limits.LimitExceeded(f"{what} is {n:,}, more than {limits.get('ports'):,} ports", "ports")
    return n


PortCount = Annotated[int, BeforeValidator(_evaluate), AfterValidator(check_port_count),
                      WithJsonSchema({"anyOf": [{"type": "integer", "minimum": 1, "maximum": limits.LIMITS["ports"].default},
                                                _EXPR_SCHEMA]})]


class ParamsModel(BaseModel):
    """Base of every block's parameter model: unknown fields are errors; values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, defer_build=True)


def field_error(model: type[BaseModel] | BaseModel, field: str, message: str, hint: str = "") -> ValidationError:
    """An error about one field, for a validator that checks several fields together: raise
    it and the diagram error points at that field's value (a ValueError raised by a model
    validator can only point at the block). `hint` says what to do (default: the field's
    description)."""
    title = model.__name__ if isinstance(model, type) else type(model).__name__
    # the message is passed as context, not as the template: braces in it are not placeholders
    error = PydanticCustomError("value_error", "{message}", {"message": message, "hint": hint})
    return ValidationError.from_exception_data(title, [InitErrorDetails(type=error, loc=(field,), input=None)])


def refuse_computed(model: type[BaseModel], data: Any, fields: tuple[str, ...], source: str) -> None:
    """Raise a `field_error` if the raw params `data` set any of `fields`, which a validator
    fills in from `source` (e.g. "the diagram's params"): users never write them."""
    if isinstance(data, dict):
        for key in fields:
            if key in data:
                raise field_error(model, key, f"'{key}' is computed from {source}; do not set it")


def _has_numeric_marker(annotation: Any) -> bool:
    """True if `annotation` is (an Optional/Union of) a type annotated with `NUMERIC`."""
    if any(isinstance(m, NumericMarker) for m in getattr(annotation, "__metadata__", ())):
        return True
    return any(_has_numeric_marker(a) for a in get_args(annotation) if a is not type(None))


def numeric_fields(model: type[BaseModel]) -> list[str]:
    """Names of the numeric (array-bound, sweepable) fields of a params model, including
    ``Optional[Scalar]`` and the like (a None value is then simply not bound)."""
    return [name for name, f in model.model_fields.items()
            if any(isinstance(m, NumericMarker) for m in f.metadata) or _has_numeric_marker(f.annotation)]


# ----------------------------------------------------------------------------------------------
# The scope of a diagram's ``params`` section


#: An unsigned decimal number literal (what `parse` reads as one float, e.g. '5.0345', '1e-3', '42').
PLAIN_NUMBER = re.compile(r"(?:0|[1-9][0-9]*)(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?|\.[0-9]+(?:[eE][-+]?[0-9]+)?")


class Scope:
    """Named parameter values of one diagram level, evaluated lazily in dependency order.

    `raw` maps names to numbers, lists or expression strings (as written in YAML);
    `overrides` replace raw values (already-evaluated numbers, or expression strings
    evaluated in `override_scope`, the parent level for subsystem params). `folder` is the
    folder of the level's file (None: the current folder), for params that name files.
    """

    def __init__(self, raw: Mapping[str, Any], file: str = "<diagram>",
                 locs: Mapping[str, Location] | None = None,
                 overrides: Mapping[str, Any] | None = None,
                 override_scope: "Scope | None" = None,
                 override_locs: Mapping[str, Location] | None = None, folder: str | None = None) -> None:
        self.raw = dict(raw)
        self.file = file
        self.folder = folder  # the folder of the level's file: paths in block params are relative to it
        self.locs = dict(locs or {})
        self.values: dict[str, Any] = {}
        self._busy: list[str] = []
        self.overrides = dict(overrides or {})
        self.override_scope = override_scope
        self.override_locs = dict(override_locs or {})
        self._evaluated: dict[str, tuple[Any, frozenset]] = {}  # expression text -> (its value here, its names)
        #: while a set, every name read through `get` is added to it (what a block's params depend
        #: on: a batch re-validates a block only when one of these has another value, elaborate.py)
        self.reads: set[str] | None = None

    def names(self) -> list[str]:
        return list(self.raw)

    def fresh(self) -> "Scope":
        """This scope as made, with nothing evaluated yet."""
        return Scope(self.raw, self.file, self.locs, self.overrides, self.override_scope, self.override_locs,
                     self.folder)

    def loc(self, name: str) -> Location:
        return self.locs.get(name, Location(self.file))

    def get(self, name: str) -> Any:
        if self.reads is not None:
            self.reads.add(name)
        if name in self.values:
            return self.values[name]
        if name in self._busy:
            cycle = self._busy[self._busy.index(name):] + [name]
            given = [n for n in cycle if n in self.overrides]  # an override made the cycle: point at it
            where = self.override_locs.get(given[0], self.loc(given[0])) if given else self.loc(name)
            raise DiagramError(f"params refer to each other in a cycle: {' -> '.join(cycle)}",
                               where, path=f"params.{given[0] if given else name}",
                               hint=f"the value given for '{given[0]}' refers back to itself through the "
                                    "cycle: give it a number or other params" if given else
                               "give one of them a value that does not depend on the others")
        if name not in self.raw:
            raise KeyError(name)
        self._busy.append(name)
        try:
            if name in self.overrides:
                source = self.overrides[name]
                scope = self.override_scope or self
                loc = self.override_locs.get(name, self.loc(name))
            else:
                source, scope, loc = self.raw[name], self, self.loc(name)
            value = scope._value_of(source, loc, name)
        finally:
            self._busy.pop()
        self.values[name] = value
        return value

    def _value_of(self, source: Any, loc: Location, name: str) -> Any:
        if isinstance(source, bool):
            return np.bool_(source)
        if isinstance(source, (int, float)):
            return np.float64(source)
        if isinstance(source, np.ndarray):
            return source
        if isinstance(source, str):
            return self.evaluate(source, loc, what=f"params.{name}")
        if isinstance(source, list):
            try:
                rows = [self._value_of(v, loc, name) for v in source]
                arr = np.array(rows, dtype=float)
            except (ValueError, TypeError):
                raise DiagramError(f"param '{name}' must be a number, an expression or a list of them",
                                   loc, path=f"params.{name}") from None
            return arr
        raise DiagramError(f"param '{name}' must be a number, an expression or a list of them, "
                           f"not {type(source).__name__}", loc, path=f"params.{name}")

    def resolve_names(self, names: frozenset) -> dict[str, Any]:
        env = {}
        for n in sorted(names):
            try:
                env[n] = self.get(n)
            except KeyError:
                raise _expr.ExprError(f"unknown name '{n}'", hint=self.name_hint(n)) from None
        return env

    def expression_value(self, source: str) -> Any:
        """The value of an expression string in this scope (ExprError, LimitExceeded). It is
        kept: in one scope the same text always has the same value, so 10,000 blocks that share
        one expression evaluate (and are charged for) it once."""
        known = self._evaluated.get(source)
        if known is None and len(source) <= 40 and PLAIN_NUMBER.fullmatch(source.strip()):
            # a number written as text (a swept or drawn value): its value, as parsing would give,
            # without filling the parse cache with one entry per value
            limits.meter().charge(1)
            known = self._evaluated[source] = (np.float64(float(source)), frozenset())
        if known is None:
            parsed = _expr.parse(source)
            env = self.resolve_names(parsed.names)
            _charge_cost(parsed, env)
            known = self._evaluated[source] = (_expr.evaluate(parsed, env), parsed.names)
        elif self.reads is not None:
            self.reads.update(known[1])
        return known[0]

    def evaluate(self, source: str, loc: Location, what: str = "") -> Any:
        """Evaluate an expression string in this scope, raising a located DiagramError."""
        try:
            return self.expression_value(source)
        except _expr.ExprError as exc:
            raise DiagramError(exc.message, loc, path=what, hint=exc.hint) from None
        except limits.LimitExceeded as exc:
            raise DiagramError(str(exc), loc, path=what, hint=exc.hint) from None

    def name_hint(self, name: str) -> str:
        """What to say about an unknown `name`: the nearest param, else the params in scope."""
        near = difflib.get_close_matches(name, self.raw, n=1)
        if near:
            return f"did you mean '{near[0]}'?"
        known = sorted(self.raw)
        listed = ", ".join(known[:12]) + (f", ... ({len(known)} in all)" if len(known) > 12 else "")
        return (f"the params here are {listed}" if known else "this diagram has no params") + \
            "; numbers are written with digits (5, 2.5e-3), and functions as listed in docs/format.md"

    def take_values(self, other: "Scope", changed: set[str]) -> None:
        """Take the values and evaluated expressions of `other`, the same level's scope for
        another batch instance, except those of the names in `changed` and the expressions
        that refer to them: the caller knows the rest have the same values here
        (engine/plan/batchelab.py)."""
        self.values.update((k, v) for k, v in other.values.items() if k not in changed)
        self._evaluated.update((text, known) for text, known in other._evaluated.items()
                               if known[1].isdisjoint(changed))

    def evaluate_all(self) -> dict[str, Any]:
        return {n: self.get(n) for n in self.raw}

    def values_of(self, names: set[str]) -> dict[str, Any]:
        """The values of `names` (those a block's params read), an `Unreadable` for a name
        that fails to evaluate (a validator that coped with it)."""
        out: dict[str, Any] = {}
        for name in sorted(names):
            try:
                out[name] = self.get(name)
            except (KeyError, DiagramError):
                out[name] = Unreadable()
        return out


class Unreadable:
    """A param value that could not be had: equal to nothing, so never taken for unchanged."""

    def __eq__(self, other: object) -> bool:
        return False

    __hash__ = None  # type: ignore[assignment]


def _charge_cost(parsed: "_expr.Expr", env: Mapping[str, Any]) -> None:
    """Charge an evaluation to the diagram's `expr_cost` budget before it runs.

    Every operation of the language is elementwise, so no intermediate is larger than the
    broadcast of its operands: operations x that size bounds the work (and refuses, say,
    a (100000, 1) matrix times a 100000-vector before it allocates 80 GB).
    """
    shapes = [np.shape(v) for v in env.values()]
    if not any(shapes):  # scalars (most params): one element
        shape: tuple = ()
        size = 1
    else:
        try:
            shape = np.broadcast_shapes(*shapes)
        except ValueError:  # operands that do not broadcast: evaluation fails with its own message
            shape = max(shapes, key=lambda sh: int(np.prod(sh)))
        size = int(np.prod(shape))
    if size > limits.get("param_elements"):  # the value would be this large: refused before it exists
        raise limits.LimitExceeded(f"the value would have {size:,} elements ({' x '.join(map(str, shape))}), "
                                   f"more than {limits.get('param_elements'):,}", "param_elements")
    limits.meter().charge(parsed.nodes * max(size, 1))
