"""`ops`, for what numpy leaves unordered in a block's computation.

`ops` is for block authors: its functions
take numpy arrays (the interpreter) or traced values (generated code) alike and fix the
order of every floating-point operation, so the backends agree bit for bit by construction.
`ops.gaussian(seed, sample, element)` is the counter-based noise of the sensors
(engine/model/noise.py).
"""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from .noise import gaussian
from .trace import TraceError, Traced, chain, pairwise


# -- ops: explicit order -------------------------------------------------------------------------


def total(a: Any) -> Any:
    """The sum over the last axis, added left to right: ``a[..., 0] + a[..., 1] + ...``."""
    if isinstance(a, Traced):
        return a._reduce(-1, lambda cs, last: chain(np.add, cs), "total")
    a = np.asarray(a)
    out = a[..., 0]
    for j in range(1, a.shape[-1]):
        out = out + a[..., j]
    return out


def full(n: int, value: Any) -> Any:
    """``np.full(n, value)`` of a number or of the time t: a scalar batch array (N,)."""
    if isinstance(value, Traced):
        if value.batched or value.ndim:
            raise TraceError("ops.full takes a number or the time t")
        return Traced(value.cells.reshape(1), n, True)
    return np.full(n, value)


def _all_zero(c: Any) -> bool:
    if isinstance(c, Traced):
        return all(n.op == "lit" and n.value == 0 for n in c.cells.reshape(-1))
    return bool(np.all(np.asarray(c) == 0))


def dot(coefficients: Any, values: Any) -> Any:
    """``sum_j c[..., j] * v[..., j]`` added left to right, leaving out the terms whose
    coefficient is zero in every batch instance (so a zero coefficient of an infinite value
    adds nothing, not NaN); no term left gives zeros. A coefficient of 1 multiplies by nothing
    in generated code (exactly: x * 1.0 is x). For matrix rows of params: TransferFunction."""
    out = None
    for j in range(coefficients.shape[-1]):
        c = coefficients[..., j]
        if _all_zero(c):
            continue
        term = c * values[..., j]
        out = term if out is None else out + term
    return coefficients[..., 0] * 0.0 if out is None else out


ops = SimpleNamespace(total=total, dot=dot, full=full, pairwise=pairwise, gaussian=gaussian)
