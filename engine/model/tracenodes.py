"""The expression nodes a trace records (`Node`), and building them: literals, folding the
operations on literals to their value as numpy computes it, casts, and the orders of sums
(`chain` left to right, `pairwise` as numpy's sum). `engine/model/trace.py` builds `Traced`
arrays of these nodes; `engine/plan/tracegen.py` writes code from them.
"""
from __future__ import annotations

from typing import Any

import numpy as np


class TraceError(TypeError):
    """A block's method did something a trace cannot record (the message says what)."""


class Node:
    """One element of a traced array: an operation on other nodes, or a leaf.

    Leaves: ``op == "ref"`` (a name in the generated code, `value` its text), ``"lit"`` (a
    Python value uniform over the batch) and ``"col"`` (a param column that varies over the
    batch, `value` an (N,) array). `dtype` is a numpy dtype; `attrs` extra operation data.
    """

    __slots__ = ("op", "args", "dtype", "value", "attrs")

    def __init__(self, op: str, args: tuple = (), dtype: Any = np.float64, value: Any = None,
                 attrs: tuple = ()) -> None:
        self.op, self.args, self.dtype, self.value, self.attrs = op, args, np.dtype(dtype), value, attrs


def lit(value: Any) -> Node:
    v = value.item() if isinstance(value, np.generic) else value
    return Node("lit", (), np.asarray(value).dtype if not isinstance(value, (bool, int, float)) else
                np.asarray(value).dtype, v)


def _dummy(node: Node) -> np.ndarray:
    return np.ones(1, dtype=node.dtype)


def fold(ufunc: np.ufunc, args: tuple[Node, ...], attrs: tuple = ()) -> Node:
    """A node for ``ufunc(*args)``: its value when every argument is a literal (computed by
    numpy on arrays, as the interpreter does), else an operation."""
    with np.errstate(all="ignore"):
        if all(a.op == "lit" for a in args):
            value = ufunc(*[np.array([a.value], dtype=a.dtype) for a in args])[0]
            return Node("lit", (), value.dtype, value.item())
        dtype = ufunc(*[_dummy(a) for a in args]).dtype
    if dtype.kind not in "fbiu" or dtype.itemsize != 8 and dtype.kind != "b":
        raise TraceError(f"np.{ufunc.__name__} of {', '.join(str(a.dtype) for a in args)} computes in "
                         f"{dtype}, which generated code (float64, int64, uint64, bool) does not reproduce")
    if ufunc in (np.subtract, np.add) and dtype == np.float64 and args[0].dtype == np.float64:
        zero = args[1]  # x - 0.0 and x + (-0.0) are x exactly (-0.0 included): gravity's zero terms
        if zero.op == "lit" and zero.value == 0 and (np.signbit(zero.value) == (ufunc is np.add)):
            return args[0]
    if ufunc is np.multiply and dtype == np.float64:  # x * 1.0 is x, x * -1.0 is -x, exactly
        for a, b in (args, args[::-1]):
            if b.op == "lit" and b.value in (1.0, -1.0) and b.dtype == np.float64 and a.dtype == np.float64:
                return a if b.value == 1.0 else Node("negative", (a,), dtype)  # exactly -a
    return Node(ufunc.__name__, tuple(args), dtype, None, attrs)


def _cast(node: Node, dt: np.dtype) -> Node:
    if node.op == "lit":
        return Node("lit", (), dt, np.array([node.value], dtype=node.dtype).astype(dt)[0].item())
    return Node("cast", (node,), dt)


def chain(ufunc: np.ufunc, cells: list) -> Node:
    """``ufunc`` applied left to right over `cells` (numpy's order for a reduction that does
    not run along the contiguous axis, and for prod, min and max)."""
    out = cells[0]
    for c in cells[1:]:
        out = fold(ufunc, (out, c))
    return out


def pairwise(cells: list) -> Node:
    """The sum of `cells` in the order of numpy's ``sum`` along a contiguous axis: in order
    below 8 terms, else 8 interleaved partial sums combined as a tree, and halves above 128
    (numpy's PW_BLOCKSIZE, the first half a multiple of 8)."""
    n = len(cells)
    if n < 8:
        return chain(np.add, cells)
    if n > 128:
        half = n // 2 - (n // 2) % 8
        return fold(np.add, (pairwise(cells[:half]), pairwise(cells[half:])))
    body = n - n % 8
    r = [chain(np.add, cells[j:body:8]) for j in range(8)]
    add = lambda a, b: fold(np.add, (a, b))  # noqa: E731
    tree = add(add(add(r[0], r[1]), add(r[2], r[3])), add(add(r[4], r[5]), add(r[6], r[7])))
    return chain(np.add, [tree] + cells[body:])
