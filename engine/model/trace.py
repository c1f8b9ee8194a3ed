"""Traced arrays: run a block's numpy methods on symbols to record what they compute.

A `Traced` value stands for a batch array of shape ``(N, *shape)`` (or, when not
`batched`, an ordinary array without a batch axis, like the time ``t``). It holds one
`Node` per element of its trailing shape: element j of the batch array is one *cell*, a
float for N = 1 or an (N,) column for a batch (see engine/plan/codegen.py). Arithmetic,
comparisons, numpy ufuncs (``__array_ufunc__``) and a few numpy functions
(``__array_function__``: where, clip, stack, concatenate, sum, ...) build new nodes, so a
block's ordinary ``output``/``derivative``/``update`` run unchanged on traced inputs and give
the expression of every result element. `engine/plan/tracegen.py` writes code from the nodes.

What numpy leaves unordered (a sum's association) is fixed here to numpy's own order on the
block's arrays, so the interpreter and the generated code round alike. Control flow on a
traced value (``if x > 0:``) cannot be traced: it raises `TraceError` (use ``np.where``).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .tracenodes import Node, TraceError, _cast, chain, fold, lit, pairwise  # noqa: F401 (names of a trace)

def _cells_of(value: Any, n: int) -> tuple[np.ndarray, bool]:
    """(object array of nodes, batched) for a traced value, a numpy array or a Python scalar;
    a plain array has no batch axis (a constant of the block's code)."""
    if isinstance(value, Traced):
        return value.cells, value.batched
    arr = np.asarray(value)
    if arr.dtype == object:
        raise TraceError(f"cannot trace a value of type {type(value).__name__}")
    cells = np.empty(arr.shape, dtype=object)
    for idx in np.ndindex(arr.shape):
        cells[idx] = lit(arr[idx] if arr.ndim else (value if isinstance(value, (bool, int, float)) else arr[()]))
    return cells, False


class Traced:
    """A symbolic batch array (see the module docstring). `cells` has a leading axis of size
    1 standing for the batch axis of size `n` when `batched`."""

    __array_priority__ = 1000

    def __init__(self, cells: np.ndarray, n: int, batched: bool = True) -> None:
        self.cells, self.n, self.batched = cells, n, batched

    # -- what numpy code reads ---------------------------------------------------------------

    @property
    def shape(self) -> tuple:
        s = self.cells.shape
        return ((self.n,) + s[1:]) if self.batched else s

    @property
    def ndim(self) -> int:
        return self.cells.ndim

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def dtype(self) -> np.dtype:
        flat = self.cells.reshape(-1)
        return np.result_type(*[c.dtype for c in flat]) if flat.size else np.dtype(np.float64)

    def __len__(self) -> int:
        return self.shape[0]

    def __bool__(self) -> bool:
        raise TraceError("the block's code branches on a signal or param value (if/and/or/while): "
                         "write it with np.where, np.minimum, ... so that every backend can derive it")

    __float__ = __int__ = __index__ = lambda self: self.__bool__()  # noqa: E731

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    def _batch_key(self, key: Any) -> tuple:
        key = key if isinstance(key, tuple) else (key,)
        if self.batched and key and key[0] is not Ellipsis and key[0] is not None:
            if key[0] != slice(None):
                raise TraceError("the block's code indexes the batch axis (axis 0): index the "
                                 "element axes only, as in v[:, 0] or v[..., 0]")
        return key

    def __getitem__(self, key: Any) -> "Traced":
        if isinstance(key, Traced) or (isinstance(key, tuple) and any(isinstance(k, Traced) for k in key)):
            raise TraceError("indexing with a traced value (a mask or an index from a signal) "
                             "cannot be traced: use np.where")
        return Traced(np.asarray(self.cells[self._batch_key(key)], dtype=object), self.n, self.batched)

    def reshape(self, *shape: Any) -> "Traced":
        shape = tuple(shape[0]) if len(shape) == 1 and isinstance(shape[0], (tuple, list)) else shape
        if self.batched:
            if not shape or shape[0] != self.n:
                raise TraceError(f"reshape{shape} of a batch array must keep the batch axis "
                                 f"first ({self.n}, ...)")
            shape = (1,) + tuple(shape[1:])
        return Traced(self.cells.reshape(shape), self.n, self.batched)

    def astype(self, dtype: Any, copy: bool = True) -> "Traced":
        dt = np.dtype(dtype)
        return self._map(lambda c: c if c.dtype == dt else _cast(c, dt))

    def copy(self) -> "Traced":
        return self

    def _map(self, f) -> "Traced":
        out = np.empty(self.cells.shape, dtype=object)
        for idx in np.ndindex(self.cells.shape):
            out[idx] = f(self.cells[idx])
        return Traced(out, self.n, self.batched)

    # -- reductions (over element axes) --------------------------------------------------------

    def _reduce(self, axis: Any, combine, name: str) -> "Traced":
        ax = self.ndim - 1 if axis is None and self.ndim == 2 else axis
        if ax is None or not isinstance(ax, int):
            raise TraceError(f"{name}() of a traced array needs axis= an element axis")
        ax %= self.ndim
        if self.batched and ax == 0:
            raise TraceError(f"{name}() over the batch axis cannot be traced")
        moved = np.moveaxis(self.cells, ax, -1)
        out = np.empty(moved.shape[:-1], dtype=object)
        last = ax == self.ndim - 1
        for idx in np.ndindex(out.shape):
            out[idx] = combine(list(moved[idx]), last)
        return Traced(out, self.n, self.batched)

    def sum(self, axis: Any = None, **kw: Any) -> "Traced":
        return self._reduce(axis, lambda cs, last: pairwise(cs) if last else chain(np.add, cs), "sum")

    def prod(self, axis: Any = None, **kw: Any) -> "Traced":
        return self._reduce(axis, lambda cs, last: chain(np.multiply, cs), "prod")

    def min(self, axis: Any = None, **kw: Any) -> "Traced":
        return self._reduce(axis, lambda cs, last: chain(np.minimum, cs), "min")

    def max(self, axis: Any = None, **kw: Any) -> "Traced":
        return self._reduce(axis, lambda cs, last: chain(np.maximum, cs), "max")

    def any(self, axis: Any = None, **kw: Any) -> "Traced":
        return self._reduce(axis, lambda cs, last: chain(np.logical_or, cs), "any")

    def all(self, axis: Any = None, **kw: Any) -> "Traced":
        return self._reduce(axis, lambda cs, last: chain(np.logical_and, cs), "all")

    # -- numpy protocols -----------------------------------------------------------------------

    def __array_ufunc__(self, ufunc: np.ufunc, method: str, *inputs: Any, **kwargs: Any) -> Any:
        if method != "__call__" or kwargs:
            raise TraceError(f"np.{ufunc.__name__}.{method} (or its keyword arguments) cannot be traced")
        if ufunc is np.power:
            return power(inputs[0], inputs[1], self.n)
        return apply(ufunc, inputs, self.n)

    def __array_function__(self, func: Any, types: Any, args: tuple, kwargs: dict) -> Any:
        impl = FUNCTIONS.get(func.__name__)
        if impl is None:
            raise TraceError(f"np.{func.__name__} cannot be traced: see docs/extending.md for the "
                             "numpy functions a block may use")
        return impl(self.n, *args, **kwargs)

    # -- operators -------------------------------------------------------------------------------

    def __add__(self, o): return apply(np.add, (self, o), self.n)              # noqa: E704
    def __radd__(self, o): return apply(np.add, (o, self), self.n)             # noqa: E704
    def __sub__(self, o): return apply(np.subtract, (self, o), self.n)         # noqa: E704
    def __rsub__(self, o): return apply(np.subtract, (o, self), self.n)        # noqa: E704
    def __mul__(self, o): return apply(np.multiply, (self, o), self.n)         # noqa: E704
    def __rmul__(self, o): return apply(np.multiply, (o, self), self.n)        # noqa: E704
    def __truediv__(self, o): return apply(np.true_divide, (self, o), self.n)  # noqa: E704
    def __rtruediv__(self, o): return apply(np.true_divide, (o, self), self.n)  # noqa: E704
    def __floordiv__(self, o): return apply(np.floor_divide, (self, o), self.n)   # noqa: E704
    def __rfloordiv__(self, o): return apply(np.floor_divide, (o, self), self.n)  # noqa: E704
    def __mod__(self, o): return apply(np.remainder, (self, o), self.n)        # noqa: E704
    def __rmod__(self, o): return apply(np.remainder, (o, self), self.n)       # noqa: E704
    def __pow__(self, o): return power(self, o, self.n)                        # noqa: E704
    def __rpow__(self, o): return apply(np.power, (o, self), self.n)           # noqa: E704
    def __neg__(self): return apply(np.negative, (self,), self.n)              # noqa: E704
    def __pos__(self): return self                                             # noqa: E704
    def __abs__(self): return apply(np.absolute, (self,), self.n)              # noqa: E704
    def __lt__(self, o): return apply(np.less, (self, o), self.n)              # noqa: E704
    def __le__(self, o): return apply(np.less_equal, (self, o), self.n)        # noqa: E704
    def __gt__(self, o): return apply(np.greater, (self, o), self.n)           # noqa: E704
    def __ge__(self, o): return apply(np.greater_equal, (self, o), self.n)     # noqa: E704
    def __eq__(self, o): return apply(np.equal, (self, o), self.n)             # noqa: E704
    def __ne__(self, o): return apply(np.not_equal, (self, o), self.n)         # noqa: E704
    def __and__(self, o): return apply(np.bitwise_and, (self, o), self.n)      # noqa: E704
    def __rand__(self, o): return apply(np.bitwise_and, (o, self), self.n)     # noqa: E704
    def __or__(self, o): return apply(np.bitwise_or, (self, o), self.n)        # noqa: E704
    def __ror__(self, o): return apply(np.bitwise_or, (o, self), self.n)       # noqa: E704
    def __xor__(self, o): return apply(np.bitwise_xor, (self, o), self.n)      # noqa: E704
    def __invert__(self): return apply(np.invert, (self,), self.n)             # noqa: E704
    def __rshift__(self, o): return apply(np.right_shift, (self, o), self.n)   # noqa: E704
    def __rrshift__(self, o): return apply(np.right_shift, (o, self), self.n)  # noqa: E704
    def __lshift__(self, o): return apply(np.left_shift, (self, o), self.n)    # noqa: E704
    def __rlshift__(self, o): return apply(np.left_shift, (o, self), self.n)   # noqa: E704

    def __round__(self, ndigits: Any = None) -> "Traced":
        """``round(x)`` of an unbatched float (the time, as in ``round(t / Ts)``): the nearest
        int64, ties to even, as Python's round and np.rint."""
        if ndigits is not None or self.batched or self.ndim:
            raise TraceError("round() is traced for a number computed from the time t only "
                             "(round(t / Ts)); for signals use np.rint")
        cell = self.cells[()]
        if cell.dtype.kind != "f":
            raise TraceError(f"round() of a {cell.dtype} value cannot be traced")
        if cell.op == "lit":
            return Traced(np.array(lit(round(cell.value)), dtype=object), self.n, False)
        return Traced(np.array(Node("round", (cell,), np.int64), dtype=object), self.n, False)
    __hash__ = None  # type: ignore[assignment]


def broadcast_cells(values: tuple, n: int) -> tuple[list[np.ndarray], bool]:
    """The operands' node arrays broadcast against each other, and whether the result has a
    batch axis. A batch axis is never paired with an element axis (what `lift` prevents)."""
    pairs = [_cells_of(v, n) for v in values]
    ndim = max(c.ndim for c, _ in pairs)
    batched = any(b for _, b in pairs)
    if any(b and c.ndim < ndim for c, b in pairs):
        raise TraceError("a batch array of fewer axes is broadcast against one of more axes: its "
                         "batch axis would meet an element axis (use blockrun.engine.lift)")
    try:
        return list(np.broadcast_arrays(*[c for c, _ in pairs])), batched
    except ValueError:
        shapes = " and ".join(str(c.shape) for c, _ in pairs)
        raise TraceError(f"operands of element shapes {shapes} do not broadcast") from None


def apply(ufunc: np.ufunc, inputs: tuple, n: int, attrs: tuple = ()) -> Traced:
    """``ufunc(*inputs)`` elementwise on traced values, arrays and scalars."""
    cells, batched = broadcast_cells(inputs, n)
    out = np.empty(cells[0].shape, dtype=object)
    for idx in np.ndindex(out.shape):
        out[idx] = fold(ufunc, tuple(c[idx] for c in cells), attrs)
    return Traced(out, n, batched)


def power(base: Any, exponent: Any, n: int) -> Traced:
    """``base ** exponent``: numpy computes a one-number exponent (stride 0) of 2, 0.5 or -1 by a
    shortcut (square, sqrt, reciprocal), a bound param's exponent array by its pow(); the node
    remembers which (attrs ``("scalar",)``) so that the code rounds as the interpreter did."""
    scalar = not isinstance(exponent, Traced) and np.ndim(exponent) == 0
    return apply(np.power, (base, exponent), n, ("scalar",) if scalar else ())


def traced_param(value: Any, n: int) -> Any:
    """A bound param as the block sees it in a trace: a numeric (N, *shape) array becomes a
    traced batch array whose cells are literals where uniform over the batch and (N,) columns
    where not; a tuple or list of them, each so; anything else is left as it is."""
    if isinstance(value, (tuple, list)):
        return type(value)(traced_param(v, n) for v in value)
    if not isinstance(value, np.ndarray) or value.ndim == 0 or value.shape[0] != n or value.dtype == object:
        return value
    cols = value.reshape(n, -1)
    cells = np.empty(cols.shape[1], dtype=object)
    for j in range(cols.shape[1]):
        col = cols[:, j]
        first = col[0]
        uniform = np.all(col == first) and not (col.dtype.kind == "f" and np.isnan(first))
        cells[j] = Node("lit", (), col.dtype, first.item()) if uniform or n == 1 else \
            Node("col", (), col.dtype, np.array(col))
    return Traced(cells.reshape((1,) + value.shape[1:]), n, True)


def refs(names: list[str], shape: tuple, dtype: Any, n: int, batched: bool = True) -> Traced:
    """A traced array whose cells are the code names `names` (C order of `shape`)."""
    cells = np.empty(len(names), dtype=object)
    for j, name in enumerate(names):
        cells[j] = Node("ref", (), dtype, name, () if batched else ("unbatched",))
    return Traced(cells.reshape(((1,) if batched else ()) + tuple(shape)), n, batched)


# -- the numpy functions a traced block may call (``__array_function__``); each result rounds
# as numpy's does on the block's arrays ------------------------------------------------------


def _n(values: Any) -> int:
    for v in (values if isinstance(values, (list, tuple)) else (values,)):
        if isinstance(v, Traced):
            return v.n
    raise TraceError("no traced value among the arguments")


def _where(n: int, condition: Any, x: Any = None, y: Any = None) -> Traced:
    if x is None or y is None:
        raise TraceError("np.where(condition) (the indices form) cannot be traced; give np.where(c, x, y)")
    return apply(np.where, (condition, x, y), n)


def _clip(n: int, a: Any, a_min: Any, a_max: Any, **kw: Any) -> Traced:
    if kw:
        raise TraceError("np.clip's keyword arguments cannot be traced")
    return apply(np.clip, (a, a_min, a_max), n)


def _join(n: int, arrays: Any, axis: int, stack: bool) -> Traced:
    parts = [v if isinstance(v, Traced) else traced_param(np.asarray(v), n) for v in arrays]
    if not all(isinstance(p, Traced) and p.batched for p in parts):
        raise TraceError("np.stack/np.concatenate of traced values need batch arrays (N, ...) throughout")
    if axis == 0 or (axis < 0 and axis % (parts[0].ndim + stack) == 0):
        raise TraceError("np.stack/np.concatenate along the batch axis (axis 0) cannot be traced")
    cells = [p.cells for p in parts]
    joined = np.stack(cells, axis=axis) if stack else np.concatenate(cells, axis=axis)
    return Traced(joined, n, True)


def _stack(n: int, arrays: Any, axis: int = 0, **kw: Any) -> Traced:
    return _join(_n(list(arrays)), arrays, axis, True)


def _concatenate(n: int, arrays: Any, axis: int = 0, **kw: Any) -> Traced:
    return _join(_n(list(arrays)), arrays, axis, False)


def _broadcast_to(n: int, array: Any, shape: tuple, **kw: Any) -> Traced:
    if not isinstance(array, Traced):
        raise TraceError("np.broadcast_to of a plain array with a traced shape cannot be traced")
    cells = array.cells
    target = tuple(shape)
    if array.batched or (target and target[0] == n and cells.ndim < len(target)):
        target = (1,) + target[1:]
    out = np.empty(target, dtype=object)
    out[...] = np.broadcast_to(cells, target)
    return Traced(out, array.n, True if len(target) == len(shape) and shape and shape[0] == n else array.batched)


def _method(name: str):
    def call(n: int, a: Any, axis: Any = None, **kw: Any) -> Traced:
        return getattr(a, name)(axis=axis)
    return call


def _filled(value: float):
    def like(n: int, a: Traced, dtype: Any = None, **kw: Any) -> Traced:
        return a._map(lambda c: Node("lit", (), dtype or c.dtype, np.array(value, dtype=dtype or c.dtype).item()))
    return like


FUNCTIONS = {
    "where": _where, "clip": _clip, "stack": _stack, "concatenate": _concatenate,
    "broadcast_to": _broadcast_to, "sum": _method("sum"), "prod": _method("prod"),
    "min": _method("min"), "max": _method("max"), "amin": _method("min"), "amax": _method("max"),
    "any": _method("any"), "all": _method("all"), "zeros_like": _filled(0.0), "ones_like": _filled(1.0),
}
