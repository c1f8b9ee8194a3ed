"""Routing blocks: Mux, Demux, Selector, Terminator.

They move signal elements around without changing their values. Outputs never alias
inputs (each is a fresh array), so a downstream block cannot see an upstream buffer change.
"""
from __future__ import annotations

from typing import Optional, Union

import numpy as np
from pydantic import Field, field_validator, model_validator

from blockrun.engine import Block, Integer, ParamsModel, Port, PortCount, ShapeError, register
from blockrun.engine.model.block import shape_text
from blockrun.engine.model.params import field_error


def _width(shape: tuple) -> int:
    return 1 if shape == () else shape[0]


def _at_least_one(name: str, v: int) -> int:
    if v < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {v}")
    return v


class _MuxParams(ParamsModel):
    n: PortCount = Field(2, description="number of inputs [-]")

    @field_validator("n")
    @classmethod
    def _check(cls, v: int) -> int:
        return _at_least_one("n", v)


@register
class Mux(Block):
    """Concatenate signals into one vector: ``out = [in1..., in2..., ..., in_n...]``.

    Ports: ``in1``..``in_n`` (float, each scalar or vector) -> ``out`` (float, vector whose length
    is the sum of the input lengths, a scalar counting as 1; a single scalar gives a vector of 1).
    Units: elements keep their units.
    """

    family = "routing"
    unit_from_inputs = ("*",)
    outputs = (Port("out"),)
    Params = _MuxParams

    def input_ports(self):
        return tuple(Port(f"in{i + 1}") for i in range(self.params.n))

    def infer_shapes(self, in_shapes):
        if any(s is None for s in in_shapes):
            return [None]
        for port, s in zip(self.input_ports(), in_shapes):
            if len(s) > 1:
                raise ShapeError(f"{port.name} is an {shape_text(s)}; expected a scalar or a vector", port.name)
        return [(sum(_width(s) for s in in_shapes),)]

    def output(self, t, u, x, xd, p):
        return np.concatenate([v.reshape(v.shape[0], -1) for v in u], axis=1)


class _DemuxParams(ParamsModel):
    n: PortCount = Field(2, description="number of equal pieces (ignored when sizes is given) [-]")
    sizes: Optional[list[PortCount]] = Field(None, max_length=1000, description="sizes of consecutive pieces, e.g. [3, 1] [-]")

    @model_validator(mode="after")
    def _check(self):
        _at_least_one("n", self.n)
        if self.sizes is not None:
            if not self.sizes:
                raise field_error(self, "sizes", "sizes must list at least one piece size, or be left out")
            for s in self.sizes:
                _at_least_one("every entry of sizes", s)
            if "n" in self.model_fields_set and self.n != len(self.sizes):
                raise field_error(self, "n", f"n = {self.n} but sizes has {len(self.sizes)} entries: "
                                             "give only sizes, or make them agree")
        return self


@register
class Demux(Block):
    """Split a vector into consecutive pieces: ``out_k = in[a_k : a_k + size_k]``.

    With `sizes`, the pieces have those sizes (their sum must be the input length); otherwise
    there are `n` equal pieces (the input length must be divisible by `n`). A piece of size 1
    is a scalar. Ports: ``in`` (float, vector) -> ``out1``..``out_k`` (float, scalar or vector;
    k = len(sizes) or n). Units: elements keep their units.
    """

    family = "routing"
    unit_from_inputs = ("*",)
    inputs = (Port("in"),)
    Params = _DemuxParams

    def _count(self) -> int:
        return len(self.params.sizes) if self.params.sizes is not None else self.params.n

    def output_ports(self):
        return tuple(Port(f"out{i + 1}") for i in range(self._count()))

    def infer_shapes(self, in_shapes):
        sizes, n = self.params.sizes, self.params.n
        (s,) = in_shapes
        if s is None:
            return [() if k == 1 else (k,) for k in sizes] if sizes is not None else [None] * n
        if len(s) != 1:
            raise ShapeError(f"in is a {shape_text(s)}; expected a vector to split", "in",
                             "Demux splits a vector; a scalar needs no Demux")
        length = s[0]
        if sizes is not None:
            if sum(sizes) != length:
                raise ShapeError(f"in is a vector of {length}; expected a vector of {sum(sizes)} "
                                 f"(the sum of sizes {sizes})", "in",
                                 "make sizes add up to the input length")
        else:
            if length % n:
                raise ShapeError(f"in is a vector of {length}, which does not split into {n} equal "
                                 f"pieces; expected a length divisible by {n}", "in",
                                 "give sizes for unequal pieces")
            sizes = [length // n] * n
        return [() if k == 1 else (k,) for k in sizes]

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        # an int index yields a scalar piece, a slice a vector piece
        pieces, start = [], 0
        for shape in shapes.outputs:
            w = _width(shape)
            pieces.append(start if shape == () else slice(start, start + w))
            start += w
        p.pieces = tuple(pieces)
        return p

    def output(self, t, u, x, xd, p):
        v = u[0]
        outs = tuple(v[:, s].copy() for s in p.pieces)
        return outs[0] if len(outs) == 1 else outs


class _SelectorParams(ParamsModel):
    indices: Union[Integer, list[Integer]] = Field(
        ..., description="0-based index (scalar output) or list of indices (vector output) [-]")

    @field_validator("indices")
    @classmethod
    def _check(cls, v):
        items = v if isinstance(v, list) else [v]
        if not items:
            raise ValueError("indices must be an index or a non-empty list of indices")
        for i in items:
            if i < 0:
                raise ValueError(f"indices are 0-based and must be >= 0, got {i}")
        return v


@register
class Selector(Block):
    """Pick elements of a vector by 0-based index: ``out = in[indices]``.

    An int index gives a scalar output, a list of indices a vector of their count (indices
    may repeat and come in any order). Ports: ``in`` (float, vector) -> ``out`` (float,
    scalar or vector). Units: elements keep their units.
    """

    example = {"indices": [0, 2]}

    family = "routing"
    unit_from_inputs = ("*",)
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _SelectorParams

    def infer_shapes(self, in_shapes):
        idx = self.params.indices
        (s,) = in_shapes
        if s is not None:
            if len(s) != 1:
                raise ShapeError(f"in is a {shape_text(s)}; expected a vector to select from", "in")
            for i in idx if isinstance(idx, list) else [idx]:
                if i >= s[0]:
                    raise ShapeError(f"index {i} is out of range for in, a vector of {s[0]} "
                                     f"(valid indices 0..{s[0] - 1})", "in",
                                     "indices are 0-based")
        return [(len(idx),) if isinstance(idx, list) else ()]

    def output(self, t, u, x, xd, p):
        return u[0][:, self.params.indices].copy()  # an int index would be a view


class _NoParams(ParamsModel):
    pass


@register
class Terminator(Block):
    """Absorb a signal that is not used elsewhere: no computation, no outputs.

    Ports: ``in`` (any dtype, any shape) -> none. Units: any.
    """

    family = "routing"
    inputs = (Port("in", dtype="any"),)
    Params = _NoParams

    def infer_shapes(self, in_shapes):
        return []

    def output(self, t, u, x, xd, p):
        return ()
