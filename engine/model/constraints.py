"""Declared constraints on block params: one declaration that pydantic checks, the block
reference prints and the param catalogue test turns into bad values.

    time_constant: Annotated[Scalar, Bounds(gt=0)] = Field(1.0, description="... [s]")
    sample_time: Annotated[Scalar, Bounds(gt=0, or_value=-1)] = ...       # > 0, or -1
    seed: Annotated[Scalar, Bounds(ge=0, lt=2**53, whole=True)] = ...
    noise_std: Annotated[ScalarOrVector, Length(3, number=True), Bounds(ge=0)] = ...

`Bounds` holds for every number of the value (a scalar, each element of a vector or a
matrix); numbers are finite unless ``finite=False``. `Length` fixes the number of elements of
a vector param (``number=True``: a bare number, one value for every element, is valid too).
A constraint between params (lower <= upper) or between elements (increasing times) is a
model validator of the block's Params, not a declaration.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any, get_args, get_origin

import numpy as np
from pydantic import ValidationInfo
from pydantic_core import core_schema


def _number(v: float) -> str:
    """A bound as a person writes it: 0.5, -1, 1e+06, 2**53."""
    if v > 2 ** 20 and math.log2(v).is_integer():
        return f"2**{int(math.log2(v))}"
    return f"{v:g}"


@dataclass(frozen=True)
class Bounds:
    """Every number of a numeric param is in a range: `gt`/`ge` below, `lt`/`le` above, finite
    unless ``finite=False``, a whole number with ``whole=True``; `or_value` is one more value
    allowed outside the range (-1 for "the base step"). `unit` is for the message only."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    finite: bool = True
    whole: bool = False
    or_value: float | None = None
    unit: str = ""

    def __post_init__(self) -> None:
        if self.gt is not None and self.ge is not None or self.lt is not None and self.le is not None:
            raise TypeError("Bounds: give at most one lower bound (gt or ge) and one upper bound (lt or le)")

    def text(self, name: str = "it") -> str:
        """The constraint as a reader writes it: '> 0 and finite, or -1', '0 <= name < 1'."""
        low = [f"{_number(v)} {op}" for op, v in (("<", self.gt), ("<=", self.ge)) if v is not None]
        high = [f"{op} {_number(v)}" for op, v in (("<", self.lt), ("<=", self.le)) if v is not None]
        if low and high:
            parts = [f"{low[0]} {name} {high[0]}"]
        else:
            parts = [f"{'>' if self.gt is not None else '>='} {_number(self.lower())}"] if low else high
            if self.finite and not self.whole:
                parts.append("finite")
        text = " and ".join(parts) if parts else "any number"
        if self.whole:
            text = "a whole number" + (f" with {text}" if parts else "")
        return text + (f", or {_number(self.or_value)}" if self.or_value is not None else "")

    def lower(self) -> float | None:
        return self.gt if self.gt is not None else self.ge

    def upper(self) -> float | None:
        return self.lt if self.lt is not None else self.le

    def holds(self, v: float) -> bool:
        """Whether the one number `v` satisfies the constraint."""
        if self.or_value is not None and v == self.or_value:
            return True
        if math.isnan(v) or (self.finite or self.whole) and math.isinf(v):
            return False
        return ((self.gt is None or v > self.gt) and (self.ge is None or v >= self.ge)
                and (self.lt is None or v < self.lt) and (self.le is None or v <= self.le)
                and (not self.whole or v == int(v)))

    def check(self, value: Any, info: ValidationInfo) -> Any:
        if value is None:  # an unset optional param
            return value
        numbers = np.asarray(value, dtype=float).ravel()
        if not all(self.holds(float(v)) for v in numbers):
            every = "" if np.ndim(value) == 0 else ", every element"
            unit = f" [{self.unit}]" if self.unit else ""
            name = info.field_name or "the value"
            both = self.lower() is not None and self.upper() is not None
            must = "must satisfy" if both and not self.whole else "must be"
            raise ValueError(f"{name} {must} {self.text(name)}{every}{unit}, got {value!r}")
        return value

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.with_info_after_validator_function(self.check, handler(source))


@dataclass(frozen=True)
class Length:
    """A vector param of exactly `n` elements; with ``number=True`` a bare number (the same
    value for every element) is valid too."""

    n: int
    number: bool = False

    def text(self) -> str:
        return f"a number or a list of {self.n} values" if self.number else f"a vector of {self.n} values"

    def check(self, value: Any, info: ValidationInfo) -> Any:
        if value is None or self.number and not isinstance(value, list):
            return value
        if not isinstance(value, list) or len(value) != self.n or any(isinstance(v, list) for v in value):
            got = f"{len(value)} values" if isinstance(value, list) else repr(value)
            raise ValueError(f"{info.field_name} must be {self.text()}, got {got}")
        return value

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.with_info_after_validator_function(self.check, handler(source))


def _metadata(annotation: Any, found: list) -> None:
    if get_origin(annotation) is Annotated:
        inner, *meta = get_args(annotation)
        found.extend(meta)
        _metadata(inner, found)
        return
    for arg in get_args(annotation):  # Optional[...], Union[...]
        _metadata(arg, found)


def declared(field: Any) -> tuple[Bounds | None, Length | None]:
    """The `Bounds` and `Length` declared on a pydantic field (anywhere in its annotation)."""
    found = list(field.metadata)
    _metadata(field.annotation, found)
    bounds = [m for m in found if isinstance(m, Bounds)]
    lengths = [m for m in found if isinstance(m, Length)]
    if len(bounds) > 1 or len(lengths) > 1:
        raise TypeError(f"a param declares {len(bounds)} Bounds and {len(lengths)} Length: give one of each at most")
    return (bounds[0] if bounds else None), (lengths[0] if lengths else None)


def constraint_text(field: Any, name: str) -> str:
    """What `declared` says about the field `name`, for the block reference ('' when nothing)."""
    bounds, length = declared(field)
    parts = ([length.text()] if length else []) + ([bounds.text(name)] if bounds else [])
    return "; ".join(parts)
