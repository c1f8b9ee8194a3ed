"""Generated code that calls a block's numpy method: for the blocks that cannot be traced.

A block that declares it cannot be traced (`Block.not_traced`, `Block.untraced_reason`) and
writes no code by hand is called from the fused code: its inputs, state and discrete state
are built into numpy arrays from the cells, its method is called with its bound params, and
the result is unpacked into cells again. Numba cannot call Python, so it refuses such a block
(engine/backends/numba_backend.py).
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .plan import Node, Plan

_DTYPE_NAMES = {"float": "np.float64", "bool": "np.bool_", "int": "np.int64"}


def _size(shape: tuple | None) -> int:
    return int(np.prod(shape)) if shape else 1


class NumpyCalls:
    """The part of the code generator (engine/plan/codegen.py) that writes such calls. It uses
    the generator's `plan`, `batch`, `globals`, `sig_cells`, `host_slices`, `xd_slices`,
    `emit(line)` and `fresh()`."""

    plan: Plan
    batch: bool
    globals: dict[str, Any]
    sig_cells: dict[int, list[str]]
    host_slices: dict[str, tuple[int, int]]
    xd_slices: dict[int, tuple[int, int]]

    def array_of(self, cells: Sequence[str], shape: tuple | None, dtype: str = "float") -> str:
        """An expression for the numpy array (N, *shape) of `cells`."""
        dt = _DTYPE_NAMES.get(dtype, "np.float64")
        if self.batch:  # cells may be literals (uniform over the batch): broadcast them to (N,)
            n = self.plan.n
            if not shape:
                return f"np.broadcast_to(np.asarray({cells[0]}, dtype={dt}), ({n},))"
            cols = ", ".join(f"np.broadcast_to({c}, ({n},))" for c in cells)
            return f"np.stack(({cols},), axis=1).astype({dt}, copy=False)"
        if not shape:
            return f"np.array(({cells[0]},), dtype={dt})"
        return f"np.array((({', '.join(cells)},),), dtype={dt})"

    def unpack(self, target: Sequence[str], value: str, shape: tuple | None) -> None:
        """Assign the elements of the array expression `value` (N, *shape) to the locals `target`."""
        if self.batch:
            if not shape:
                self.emit(f"{target[0]} = {value}")
            else:
                self.emit(f"{', '.join(target)}, = {value}.T")
        else:
            if not shape:
                self.emit(f"{target[0]}, = {value}.tolist()")
            else:
                self.emit(f"{', '.join(target)}, = {value}[0].tolist()")

    def node_globals(self, nd: Node) -> tuple[str, str]:
        """The names under which the generated code reaches `nd`'s block and its bound params."""
        key = f"_b{nd.index}"
        if key not in self.globals:
            self.globals[key] = nd.block
            self.globals[f"_p{nd.index}"] = nd.p
        return key, f"_p{nd.index}"

    def call_args(self, nd: Node, x_names: Sequence[str], what: str) -> str:
        """The ``u, x, xd`` arguments of a call of `nd`'s method `what`, as expressions."""
        ins = []
        ports = nd.block.input_ports()
        for i, sid in enumerate(nd.ins):
            s = self.plan.signals[sid]
            if what == "output" and not ports[i].feedthrough:
                ins.append("None")  # not computed yet at this point, and not read by contract
            else:
                ins.append(self.array_of(self.sig_cells[sid], s.shape, s.dtype))
        if nd.kind == "host":
            a, b = self.host_slices[nd.path]
            h = self.plan.inports[nd.path]
            ins = [self.array_of([f"HOST[{j}]" for j in range(a, b)], h.shape, h.dtype)]
        u = f"({', '.join(ins)},)" if ins else "()"
        x = self.array_of(list(x_names), nd.x_shape) if nd.x_shape is not None else "None"
        if nd.xd_shape is not None:
            a, b = self.xd_slices[nd.index]
            xd = self.array_of([f"XD[{j}]" for j in range(a, b)], nd.xd_shape)
        else:
            xd = "None"
        return f"{u}, {x}, {xd}"

    def call_numpy(self, nd: Node, what: str, x_names: Sequence[str], t: str) -> dict[str, list[str]]:
        """Write a call of `nd`'s numpy method `what` (output, derivative, update or project);
        return its result cells as `codegen` takes them ('out<j>', 'dx', 'xd' or 'project')."""
        blk, p = self.node_globals(nd)
        r = self.fresh()
        if what == "project":
            self.emit(f"{r} = {blk}.project({self.array_of(list(x_names), nd.x_shape)}, {p})")
            cells = [self.fresh() for _ in x_names]
            self.unpack(cells, r, nd.x_shape)
            return {"project": cells}
        self.emit(f"{r} = {blk}.{what}({t}, {self.call_args(nd, x_names, what)}, {p})")
        if what == "output":
            res = {}
            outs = nd.outs
            for j, sid in enumerate(outs):
                s = self.plan.signals[sid]
                cells = [self.fresh() for _ in range(s.size)]
                self.unpack(cells, r if len(outs) == 1 else f"{r}[{j}]", s.shape)
                res[f"out{j}"] = cells
            return res
        shape = nd.x_shape if what == "derivative" else nd.xd_shape
        cells = [self.fresh() for _ in range(_size(shape))]
        self.unpack(cells, r, shape)
        return {"dx" if what == "derivative" else "xd": cells}
