"""The `Plan`: the immutable result of compiling a diagram, and the records it is made of.

A plan holds no `Diagram` and no reference back into the compile stages: what a backend, a
recording or a writer needs (the name, the source file, every signal's dtype, shape and
unit, the recorded columns and their units) is a plain field.
"""
from __future__ import annotations

import math
import pickle
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..base import limits
from ..base.errors import Location
from ..model.dtypes import NUMPY_DTYPES
from ..model.solvers import Tableau, steps_in
from .layout import StateLayout

if TYPE_CHECKING:
    from ..model.block import Block


@dataclass(frozen=True)
class Signal:
    """One block output: `dtype` float|bool|int, `shape` () or (n,), `unit` ("" unknown)."""

    id: int
    block: str
    port: str
    dtype: str
    shape: tuple
    unit: str = ""

    @property
    def name(self) -> str:
        return f"{self.block}.{self.port}"

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1


@dataclass(frozen=True)
class HostInput:
    """A value set by the embedding host: a top-level Inport or a host-driven block."""

    name: str
    index: int
    shape: tuple
    dtype: str
    default: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Node:
    """One block in execution order, with everything bound for stepping."""

    index: int
    path: str
    type: str
    kind: str                      # "block", "host" (has a host input) or "outport" (top level)
    block: Block = field(repr=False)
    p: Any = field(repr=False)
    ins: tuple[int, ...]
    in_ports: tuple[str, ...]
    outs: tuple[int, ...]
    out_ports: tuple[str, ...]
    x_start: int                   # continuous state slice in the flat state (x_stop == x_start: none)
    x_stop: int
    x_shape: tuple | None
    xd_shape: tuple | None
    period: int                    # 0: continuous (every stage); m >= 1: sampled every m steps, held
    loc: Location = field(repr=False)

    def __reduce__(self) -> tuple:
        """Pickled with `block` and `p` as pickles of their own, read on first use: a plan read
        back from the compile cache imports a block's module (and pydantic, its params models'
        library) only when something asks for the block, which a cached run on C never does."""
        state = {name: getattr(self, name) for name in self.__dataclass_fields__ if name not in _LAZY}
        unread = self.__dict__.get("_pickled", {})  # read back and not asked for: its pickle as it is
        pickled = {name: unread[name] if name in unread else
                   pickle.dumps(getattr(self, name), protocol=pickle.HIGHEST_PROTOCOL) for name in _LAZY}
        return (_unpickled_node, (state, pickled))

    def __getattr__(self, name: str) -> Any:
        pickled = self.__dict__.get("_pickled")
        if pickled is None or name not in pickled:
            raise AttributeError(f"'Node' object has no attribute {name!r}")
        value = pickle.loads(pickled.pop(name))  # our own pickle, made by __reduce__
        object.__setattr__(self, name, value)
        return value


_LAZY = ("block", "p")


def _unpickled_node(state: dict, pickled: dict) -> Node:
    node = object.__new__(Node)
    node.__dict__.update(state, _pickled=pickled)
    return node


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


@dataclass(frozen=True)
class Plan:
    """An immutable execution plan: what `Simulation` steps."""

    name: str
    nodes: tuple[Node, ...]
    major: tuple[Node, ...]        # every node, topological order (the pass at t_k)
    minor: tuple[Node, ...]        # continuous nodes only (intermediate solver stages)
    stateful: tuple[Node, ...]     # nodes with continuous state
    discrete: tuple[Node, ...]     # nodes with a discrete state
    projecting: tuple[Node, ...]   # nodes whose state is projected after each step
    signals: tuple[Signal, ...]
    nx: int
    x0: np.ndarray = field(repr=False)
    xd0: tuple = field(repr=False)
    n: int
    dt: float
    t_end: float
    n_steps: int
    solver: Tableau
    record: tuple[tuple[str, int], ...]
    inports: dict = field(repr=False)      # host input name (block path) -> HostInput
    outports: dict = field(repr=False)     # name -> signal id
    params: tuple = field(repr=False)      # evaluated top-level params, one dict per instance
    overrides: tuple = field(repr=False)
    names: dict = field(repr=False, default_factory=dict)  # signal name -> id (incl. subsystem outputs)
    source: str = ""                       # the diagram's file ('<diagram>' for text)
    record_units: dict = field(repr=False, default_factory=dict)  # record column -> unit ("" unknown)
    warnings: tuple = field(repr=False, default=())  # compile's DiagramWarnings (units across wires)
    seeds: dict = field(repr=False, default_factory=dict)  # block path -> its noise seed per instance (ints)
    layout: StateLayout = field(init=False, repr=False, compare=False)  # of a run's State (layout.py)

    def __post_init__(self) -> None:
        object.__setattr__(self, "layout", StateLayout.of(self))

    def outport_id(self, name: str) -> int:
        """Signal id read by the top-level Outport `name`, or else by the `record` column `name`
        (KeyError listing both)."""
        if name in self.outports:
            return self.outports[name]
        recorded = dict(self.record)
        if name in recorded:
            return recorded[name]
        raise KeyError(f"no top-level Outport or record column named {name!r}; outports: "
                       f"{', '.join(self.outports) or 'none'}; record: {', '.join(recorded) or 'none'}")

    def end_step(self, t_end: float | None) -> int:
        """The step index a run to `t_end` seconds ends at (None: the plan's t_end). A t_end that
        is not a finite number, or is beyond the 'steps' limit, is a ValueError that says so."""
        if t_end is None:
            return self.n_steps
        try:
            value = float(t_end)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"t_end must be a number of seconds, got {_short(t_end)}") from None
        if not math.isfinite(value):
            raise ValueError(f"t_end must be a finite number of seconds, got {value}")
        steps = value / self.dt
        if steps > limits.get("steps"):
            raise ValueError(f"t_end / dt = {steps:.3g} steps, more than {limits.get('steps'):,} steps; "
                             + limits.how_to_raise("steps"))
        return steps_in(value, self.dt)

    def host_value(self, name: str, value: Any) -> np.ndarray:
        """`value` for the host input `name`, checked and broadcast to (N, *shape) with its dtype."""
        if name not in self.inports:
            raise KeyError(f"no host input named {name!r}; inputs: {', '.join(self.inports) or 'none'}")
        h = self.inports[name]
        given = np.asarray(value) if not isinstance(value, (str, bytes)) else None
        if given is None or given.dtype.kind not in "biuf":  # None, text, objects: never a silent NaN
            raise TypeError(f"input {name!r} takes {h.dtype} numbers (shape {h.shape} per instance), "
                            f"got {type(value).__name__} {_short(value)}")
        try:
            arr = np.broadcast_to(given.astype(NUMPY_DTYPES[h.dtype]), (self.n, *h.shape))
        except ValueError:
            raise ValueError(f"input {name!r} takes shape {h.shape} (per instance), "
                             f"got {np.shape(value)}") from None
        return np.array(arr)

    def signal_id(self, name: str) -> int:
        """Signal id of 'block.port', 'block' (a single output) or a subsystem output 'sub.out'."""
        if name in self.names:
            return self.names[name]
        raise KeyError(f"no signal named {name!r}")
