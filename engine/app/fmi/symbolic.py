"""The diagram's param expressions evaluated on symbols: what an FMU computes from its parameters.

`Symbolic(d, sets)` walks the diagram as elaboration does (engine/plan/elaborate.py: the
top-level ``params`` with the ``--set`` values, each subsystem's ``params`` given in its parent,
each block's params in its level) and evaluates every expression with the top-level params
that are numbers as symbols (traced values, engine/model/trace.py: the expression language's
numpy operations build nodes). So ``omega_hover: sqrt(m * g / (4 * k))`` and a Gain's
``gain: Iz - Iy`` inside ``controller.attitude`` become expressions of ``m, g, k`` and ``Iz, Iy``
that generated code can evaluate at run time. What a block's ``bind`` then does with the value
is not seen here: `engine/app/fmi/tunable.py` checks, by recompiling, that the bound cells are
these expressions' values.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...base import expr as _expr
from ...model.trace import Node, TraceError, Traced
from ...plan.tracegen import _FunctionBody, _Renderer

#: the ref text of top-level param `name` in a symbolic value (rendered as its slot in P)
def symbol(name: str) -> str:
    return f"P@{name}"


def _names(source: Any) -> frozenset:
    if isinstance(source, str):
        try:
            return _expr.parse(source).names
        except _expr.ExprError:
            return frozenset()
    if isinstance(source, list):
        return frozenset().union(*(_names(v) for v in source)) if source else frozenset()
    return frozenset()


def is_calculated(source: Any) -> bool:
    """Whether a top-level param's source (as written, or as --set gives it) uses other params."""
    return bool(_names(source))


class _Level:
    def __init__(self, raw: dict, parent_env: "_Level | None" = None, given: dict | None = None,
                 symbols: frozenset = frozenset()) -> None:
        self.raw, self.parent, self.given, self.symbols = raw, parent_env, dict(given or {}), symbols
        self.values: dict[str, Any] = {}

    def get(self, name: str) -> Any:
        if name not in self.values:
            if name in self.given:
                self.values[name] = self.parent.value(self.given[name])
            elif name in self.symbols and not is_calculated(self.raw[name]):
                self.values[name] = Traced(np.array(Node("ref", (), np.dtype(np.float64), symbol(name)),
                                                    dtype=object), 1, False)
            else:
                self.values[name] = self.value(self.raw[name])
        return self.values[name]

    def value(self, source: Any) -> Any:
        if isinstance(source, bool):
            return None
        if isinstance(source, (int, float)):
            return np.float64(source)
        if isinstance(source, str):
            try:
                parsed = _expr.parse(source)
                env = {n: self.get(n) for n in parsed.names}
            except (_expr.ExprError, KeyError):  # a string param (signs: "++"), or not a number here
                return None
            if any(v is None for v in env.values()):
                return None
            try:
                with np.errstate(all="ignore"):
                    return parsed(env)
            except (TraceError, TypeError, ValueError):  # a function the tracer does not follow
                return None
        if isinstance(source, list):
            items = [self.value(v) for v in source]
            return None if any(v is None for v in items) else items
        return None


class Symbolic:
    """The top-level params (`top`) and each flat block's params (`blocks[path][field]`) as
    symbolic values: a traced value, a number, a list of them, or None (not a number)."""

    def __init__(self, d: Any, sets: dict, symbols: frozenset) -> None:
        raw = {**dict(d.params), **{k: v for k, v in sets.items() if "." not in k}}
        self.top_level = _Level(raw, symbols=frozenset(symbols))
        self.top = {name: self.top_level.get(name) for name in raw}
        self.blocks: dict[str, dict[str, Any]] = {}
        self._walk(d, "", self.top_level, {k: v for k, v in sets.items() if "." in k})
        self._cells: dict[tuple, Any] = {}
        self._reads: dict[int, set[str]] = {}

    def cells(self, path: str, field: str, shape: tuple) -> np.ndarray | None:
        """`cells` of block `path`'s param `field` (kept: every param's probe asks again)."""
        key = (path, field, shape)
        if key not in self._cells:
            self._cells[key] = cells(self.blocks.get(path, {}).get(field), shape)
        return self._cells[key]

    def reads(self, node: Node) -> set[str]:
        """`symbols_of` a node (kept)."""
        if id(node) not in self._reads:
            self._reads[id(node)] = symbols_of(node)
        return self._reads[id(node)]

    def _walk(self, d: Any, prefix: str, level: _Level, sets: dict) -> None:
        for name, spec in d.blocks.items():
            path = prefix + name
            if spec.type == "Subsystem":
                given = dict(spec.params.get("params") or {})
                given.update({k.rpartition(".")[2]: v for k, v in sets.items() if k.rpartition(".")[0] == path})
                self._walk(spec.sub, path + ".", _Level(dict(spec.sub.params), level, given), sets)
                continue
            raw = dict(spec.params)
            raw.update({k.rpartition(".")[2]: v for k, v in sets.items() if k.rpartition(".")[0] == path})
            self.blocks[path] = {field: level.value(v) for field, v in raw.items()}


def cells(value: Any, shape: tuple) -> np.ndarray | None:
    """The symbolic `value` as an object array of nodes broadcast to `shape` (a bound param's
    cell shape without the batch axis), or None when it has no such form."""
    if value is None:
        return None
    if isinstance(value, list):
        parts = [cells(v, ()) for v in value]
        if any(p is None for p in parts):
            return None
        arr = np.empty(len(parts), dtype=object)
        for i, p in enumerate(parts):
            arr[i] = p[()]
    elif isinstance(value, Traced):
        if value.batched:
            return None
        arr = value.cells
    else:
        v = np.asarray(value)
        if v.dtype.kind not in "fi":
            return None
        arr = np.empty(v.shape, dtype=object)
        for idx in np.ndindex(v.shape):
            arr[idx] = Node("lit", (), np.dtype(np.float64), float(v[idx]))
    try:
        return np.broadcast_to(arr, shape).copy() if arr.shape != shape else arr
    except ValueError:
        return None


def symbols_of(node: Node) -> set[str]:
    """The top-level params a node reads."""
    out, todo, seen = set(), [node], set()
    while todo:
        n = todo.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        if n.op == "ref" and isinstance(n.value, str) and n.value.startswith("P@"):
            out.add(n.value[2:])
        todo.extend(n.args)
    return out


#: node ops whose result IEEE 754 fixes (correctly rounded, or exact), so the C gives numpy's
#: value: numpy may compute sin, exp, pow, hypot ... by its own SIMD code (AVX-512), an ulp away
#: from the C library's
EXACT = {"lit", "ref", "cast", "add", "subtract", "multiply", "true_divide", "divide", "negative", "absolute",
         "fabs", "sqrt", "square", "remainder", "fmod", "floor", "ceil", "sign", "minimum", "maximum", "clip",
         "where", "less", "less_equal", "greater", "greater_equal", "equal", "not_equal", "logical_and",
         "logical_or", "logical_not", "logical_xor", "isnan", "isfinite"}


def inexact(node: Node) -> str:
    """The first op of `node` outside `EXACT` ("" if none)."""
    todo, seen = [node], set()
    while todo:
        n = todo.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        if n.op not in EXACT:
            return n.op
        todo.extend(n.args)
    return ""


def render(nodes: list[Node], names: dict[str, str], targets: list[str]) -> list[str]:
    """Scalar Python lines assigning each node's value to its target (``P[7]``), the params
    read as `names` says (symbol -> ``P[j]`` or a literal); ccode's translator makes them C."""
    body = _FunctionBody(False)
    renderer = _Renderer(body, nodes, names)
    for node, target in zip(nodes, targets):
        body.emit(f"{target} = {renderer.render(node)[0]}")
    return body.lines


def evaluate(lines: list[str], P: list[float]) -> list[float]:
    """Run `render`'s lines (generated code) on the parameter array `P`; returns P."""
    P = list(P)
    with np.errstate(all="ignore"):
        try:
            exec(compile("def _f(P):\n" + "\n".join(lines) + "\n    return P\n", "<blockrun params>", "exec"),
                 namespace := {"math": math, "np": np, "_nan": math.nan, "_inf": math.inf})
            return namespace["_f"](P)
        except (ArithmeticError, ValueError):  # math.sqrt(-1): the C gives NaN, refused at run time
            return [math.nan] * len(P)
