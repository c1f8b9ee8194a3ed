"""Binding: a typed graph's blocks with their params bound over the batch, their initial
states and host inputs, as the `Node` records a `Plan` is made of.

Each block's `bind` receives the numeric params of every batch instance, the batch size, the
base step and the block's resolved `PortShapes`; its state shapes and initial values are then
asked of the bound namespace. Nothing is written into a block.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..base.errors import DiagramError
from ..model.block import NUMPY_DTYPES, PortShapes
from ..model.params import numeric_fields
from .elaborate import Endpoint, FlatBlock
from .plan import HostInput, Node
from .typed import TypedGraph


@dataclass(frozen=True)
class Bound:
    """The bound blocks: nodes in execution order, host inputs, the initial states."""

    nodes: tuple[Node, ...]
    host: dict[str, HostInput]
    nx: int                  # size of the continuous state of one instance
    x0: np.ndarray           # (n, nx)
    xd0: tuple               # per block index: its initial discrete state (n, *shape), or None


def bind_nodes(graph: TypedGraph, instances: Sequence[Sequence[FlatBlock]], n: int, dt: float,
               sig_of: dict[Endpoint, int]) -> Bound:
    """Bind every block of `graph` over the `n` instances (their flat blocks, `graph.blocks`
    first) with base step `dt`; `sig_of` numbers the signals."""
    host: dict[str, HostInput] = {}
    x_pos = 0
    x0_parts: list[np.ndarray] = []
    xd0: list[Any] = [None] * len(graph.blocks)
    nodes_by_index: dict[int, Node] = {}
    for i, fb in enumerate(graph.blocks):
        p = _bind_params(instances, i, n, dt, graph.port_shapes[i])
        if hasattr(p, "block_path"):  # a block that names itself in messages at run time (the FMU block)
            p.block_path = fb.path
        blk = fb.block
        xs = blk.state_shape(p)
        start = x_pos
        if xs is not None:
            xs = tuple(xs)
            size = int(np.prod(xs)) if xs else 1
            try:
                init = np.broadcast_to(np.asarray(blk.initial_state(p), dtype=float), (n, *xs))
            except ValueError:
                raise DiagramError(f"initial state does not fit the state's shape {xs}", fb.spec.loc,
                                   path=fb.path, hint="give 'initial' the shape of the block's output") from None
            x0_parts.append(init.reshape(n, size))
            x_pos += size
        xds = blk.dstate_shape(p)
        if xds is not None:
            xds = tuple(xds)
            try:
                xd0[i] = np.array(np.broadcast_to(np.asarray(blk.initial_dstate(p), dtype=float), (n, *xds)))
            except ValueError:
                raise DiagramError(f"initial discrete state does not fit its shape {xds}", fb.spec.loc,
                                   path=fb.path) from None
        kind = "block"
        hp = blk.host_input()
        if hp is not None:
            kind = "host"
            if blk.input_ports():
                raise DiagramError("internal error: a block with a host input cannot have diagram inputs",
                                   fb.spec.loc, path=fb.path)
            dtype = NUMPY_DTYPES.get(hp.dtype, np.float64)
            shape = tuple(hp.shape or ())
            try:
                default = np.array(np.broadcast_to(np.asarray(blk.host_default(p)), (n, *shape)), dtype=dtype)
            except ValueError:
                raise DiagramError(f"the default value does not fit the host input's shape {shape}",
                                   fb.spec.loc, path=fb.path) from None
            host[fb.path] = HostInput(fb.path, i, shape, hp.dtype, default)
        elif fb.top_port:
            kind = "outport"
        nodes_by_index[i] = Node(
            index=i, path=fb.path, type=fb.spec.type, kind=kind, block=blk, p=p,
            ins=tuple(sig_of[ep] for ep in fb.inputs), in_ports=tuple(pt.name for pt in blk.input_ports()),
            outs=tuple(sig_of[(fb.path, pt.name)] for pt in blk.output_ports()),
            out_ports=tuple(pt.name for pt in blk.output_ports()),
            x_start=start, x_stop=x_pos, x_shape=xs, xd_shape=xds, period=graph.periods[i],
            loc=fb.spec.loc)
    x0 = np.concatenate(x0_parts, axis=1) if x0_parts else np.zeros((n, 0))
    return Bound(tuple(nodes_by_index[i] for i in graph.order), host, x_pos, x0, tuple(xd0))


def _bind_params(fbs: Sequence[Sequence[FlatBlock]], i: int, n: int, dt: float, shapes: PortShapes) -> Any:
    """Bind block i's params across the n batch instances (`fbs`: each instance's flat blocks)."""
    fb0 = fbs[0][i]
    cls = type(fb0.block)
    numeric = numeric_fields(cls.Params)
    models = [inst[i].model for inst in fbs]
    shared = all(m is fb0.model for m in models)  # most blocks of a batch: one model for all
    for model in models:
        if model is fb0.model:
            continue
        for name in cls.Params.model_fields:
            if name not in numeric and getattr(model, name) != getattr(fb0.model, name):
                raise DiagramError(f"parameter '{name}' differs between batch instances; only numeric "
                                   "parameters can vary in a batch", fb0.spec.param_loc(name), path=fb0.path,
                                   hint="run the variants as separate simulations")
    values = {}
    for name in numeric:
        if shared:
            value = getattr(fb0.model, name)
            if value is not None:
                values[name] = np.repeat(np.asarray(value, dtype=float)[np.newaxis], n, axis=0)
            continue
        rows = [getattr(m, name) for m in models]
        if any(r is None for r in rows):
            if not all(r is None for r in rows):
                raise DiagramError(f"parameter '{name}' is set in some batch instances but not others",
                                   fb0.spec.param_loc(name), path=fb0.path)
            continue
        try:
            values[name] = np.stack([np.asarray(r, dtype=float) for r in rows])
        except ValueError:
            raise DiagramError(f"parameter '{name}' has different shapes in different batch instances",
                               fb0.spec.param_loc(name), path=fb0.path) from None
    try:
        return fb0.block.bind(values, n, dt, shapes)
    except ValueError as exc:
        param = getattr(exc, "param", None)  # the param the error is about, when the block names one
        loc = fb0.spec.param_loc(param) if isinstance(param, str) else fb0.spec.loc
        hint = getattr(exc, "hint", "")
        raise DiagramError(f"{fb0.spec.type}: {exc}", loc, path=fb0.path,
                           hint=hint if isinstance(hint, str) else "") from None
