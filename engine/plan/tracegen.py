"""Fused code derived from a block's own numpy methods (see engine/model/trace.py).

`derive(gen, node, what, x_names, t)` runs the block's ``output``/``derivative``/``update``/
``project`` on traced inputs and writes the result cells through the code generator `gen`
(engine/plan/codegen.py) in its mode: scalar (Python floats, the math module; numba compiles this
text) or batch ((N,) numpy columns). A node used more than once, or more than once by its
own template (min, max, clip, sign), is computed once into a local; the rest is inlined.

A block whose methods cannot be traced says so on its class, ``not_traced = "reason"``: its
code is then its hand-written ``emit_*`` methods or a call into its numpy method.
"""
from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any, Sequence

import numpy as np

from ..model.dtypes import NUMPY_DTYPES
from ..model.noise import normal_of_counters
from ..model.trace import Node, TraceError, Traced, _cells_of, refs, traced_param

#: op -> (scalar template, batch template, args the scalar template reads more than once)
_OPS: dict[str, tuple[str, str, tuple[int, ...]]] = {
    "add": ("({0} + {1})", "({0} + {1})", ()), "subtract": ("({0} - {1})", "({0} - {1})", ()),
    "multiply": ("({0} * {1})", "({0} * {1})", ()), "true_divide": ("({0} / {1})", "({0} / {1})", ()),
    "divide": ("({0} / {1})", "({0} / {1})", ()), "floor_divide": ("({0} // {1})", "({0} // {1})", ()),
    "remainder": ("({0} % {1})", "({0} % {1})", ()), "negative": ("(-{0})", "(-{0})", ()),
    "absolute": ("abs({0})", "np.abs({0})", ()), "fabs": ("abs({0})", "np.abs({0})", ()),
    "square": ("({0} * {0})", "np.square({0})", (0,)),
    "less": ("({0} < {1})", "({0} < {1})", ()), "less_equal": ("({0} <= {1})", "({0} <= {1})", ()),
    "greater": ("({0} > {1})", "({0} > {1})", ()), "greater_equal": ("({0} >= {1})", "({0} >= {1})", ()),
    "equal": ("({0} == {1})", "({0} == {1})", ()), "not_equal": ("({0} != {1})", "({0} != {1})", ()),
    "logical_and": ("({0} and {1})", "np.logical_and({0}, {1})", ()),
    "logical_or": ("({0} or {1})", "np.logical_or({0}, {1})", ()),
    "logical_xor": ("({0} != {1})", "np.logical_xor({0}, {1})", ()),
    "logical_not": ("(not {0})", "np.logical_not({0})", ()),
    "bitwise_and": ("({0} & {1})", "({0} & {1})", ()), "bitwise_or": ("({0} | {1})", "({0} | {1})", ()),
    "bitwise_xor": ("({0} ^ {1})", "({0} ^ {1})", ()),
    "right_shift": ("({0} >> {1})", "({0} >> {1})", ()), "left_shift": ("({0} << {1})", "({0} << {1})", ()),
    "round": ("round({0})", "round({0})", ()),  # of a number from t only (Traced.__round__)
    "minimum": ("({0} if ({0} <= {1} or {0} != {0}) else {1})", "np.minimum({0}, {1})", (0, 1)),
    "maximum": ("({0} if ({0} >= {1} or {0} != {0}) else {1})", "np.maximum({0}, {1})", (0, 1)),
    "clip": ("({1} if {0} < {1} else ({2} if {0} > {2} else {0}))", "np.clip({0}, {1}, {2})", (0, 1, 2)),
    "where": ("({1} if {0} else {2})", "np.where({0}, {1}, {2})", ()),
    "sign": ("(1.0 if {0} > 0.0 else (-1.0 if {0} < 0.0 else (0.0 if {0} == 0.0 else {0})))",
             "np.sign({0})", (0,)),
    "isnan": ("({0} != {0})", "np.isnan({0})", (0,)),
}
#: numpy ufunc -> math function of the scalar code (numpy's name in batch code)
_MATH = {"sin": "sin", "cos": "cos", "tan": "tan", "arcsin": "asin", "arccos": "acos", "arctan": "atan",
         "arctan2": "atan2", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh", "sqrt": "sqrt", "exp": "exp",
         "expm1": "expm1", "log": "log", "log1p": "log1p", "log10": "log10", "log2": "log2",
         "floor": "floor", "ceil": "ceil", "hypot": "hypot", "fmod": "fmod", "isfinite": "isfinite"}
_CAST = {"f": ("float({0})", "np.asarray({0}, dtype=np.float64)"), "b": ("bool({0})", "np.asarray({0}, dtype=np.bool_)"),
         "i": ("int({0})", "np.asarray({0}, dtype=np.int64)")}
#: uint64 operations that Python ints must reduce mod 2**64 (numpy and numba wrap by themselves)
_WRAPPING = {"add": "{0} + {1}", "subtract": "{0} - {1}", "multiply": "{0} * {1}", "left_shift": "{0} << {1}"}
_MASK64 = str(2 ** 64 - 1)
#: exponents numpy's power computes by a shortcut when the exponent is one number (stride 0)
POWER_SHORTCUTS = (2.0, 0.5, -1.0)
_MAX_DEPTH = 40  # nested parentheses before a value goes to a local (Python's parser limit is 200)


def literal(value: Any) -> str:
    """A Python literal that round-trips `value` exactly."""
    if isinstance(value, (bool, np.bool_)):
        return "True" if value else "False"
    if isinstance(value, (int, np.integer)):
        return f"({int(value)})" if value < 0 else str(int(value))
    v = float(value)
    if math.isnan(v):
        return "_nan"
    if math.isinf(v):
        return "_inf" if v > 0 else "(-_inf)"
    text = repr(v)
    return f"({text})" if text.startswith("-") else text


class _Renderer:
    """Writes the nodes of one block call as code of `gen`'s mode.

    uint64 values (a noise hash, engine/model/noise.py) are written per mode: in scalar code
    as Python ints reduced mod 2**64 after +, -, * and <<; in batch code as numpy uint64
    arrays where they vary over the batch (numpy wraps), else as Python ints; for numba
    (``gen.uint64_typed``) with every literal and cast an ``np.uint64``, which numba wraps,
    and never mixed with an int64 (numba would compute that in float64)."""

    def __init__(self, gen: Any, roots: Sequence[Node], names: dict | None = None) -> None:
        self.gen, self.batch, self.names = gen, gen.batch, names or {}
        self.uint64_typed = bool(getattr(gen, "uint64_typed", False))
        self.varies: dict[int, bool] = {}
        self.uses: dict[int, int] = {}
        self.done: dict[int, tuple[str, int]] = {}
        seen: set[int] = set()
        todo = list(roots)
        for r in roots:
            self.uses[id(r)] = self.uses.get(id(r), 0) + 1
        while todo:
            node = todo.pop()
            if id(node) in seen:
                continue
            seen.add(id(node))
            for a in node.args:
                self.uses[id(a)] = self.uses.get(id(a), 0) + 1
                todo.append(a)

    def leaf(self, node: Node) -> str:
        if node.op == "ref":
            return self.names.get(node.value, node.value)
        if node.op == "lit":
            if node.dtype.kind == "u":
                return f"np.uint64({int(node.value)})" if self.uint64_typed else str(int(node.value))
            return literal(node.value)
        return self.gen.constant(node.value)

    def name(self, node: Node) -> str:
        """`node` as a name or literal (a local when it is an expression)."""
        text, depth = self.render(node)
        if depth == 0:  # a leaf, or already a local
            return text
        local = self.gen.fresh()
        self.gen.emit(f"{local} = {text}")
        self.done[id(node)] = (local, 0)
        return local

    def render(self, node: Node) -> tuple[str, int]:
        got = self.done.get(id(node))
        if got is not None:
            return got
        if not node.args:
            got = (self.leaf(node), 0)
        else:
            template, named = self.template(node)
            args = [self.name(a) if i in named else self.render(a)[0] for i, a in enumerate(node.args)]
            depth = 1 + max(self.render(a)[1] for a in node.args)
            got = (template.format(*args), depth)
            if self.uses.get(id(node), 0) > 1 or depth > _MAX_DEPTH:
                local = self.gen.fresh()
                self.gen.emit(f"{local} = {got[0]}")
                got = (local, 0)
        self.done[id(node)] = got
        return got

    def template(self, node: Node) -> tuple[str, tuple[int, ...]]:
        op, b = node.op, self.batch
        if op == "power":
            return self.power(node)
        if op == "gaussian":
            return f"{gaussian_function(self.gen)}({{0}}, {{1}}, {{2}})", ()
        if node.dtype.kind == "u":
            got = self.uint64(node)
            if got is not None:
                return got
        if op == "cast":
            return _CAST[node.dtype.kind][b], ()
        if op in ("logical_and", "logical_or", "logical_not") and not b:
            if any(a.dtype.kind != "b" for a in node.args):
                return {"logical_and": "(bool({0}) and bool({1}))", "logical_or": "(bool({0}) or bool({1}))",
                        "logical_not": "(not {0})"}[op], ()
        if op == "clip" and not b:  # numpy's clip is minimum(maximum(x, lo), hi): hi when lo > hi
            lo, hi = node.args[1:]
            if not (lo.op == hi.op == "lit" and lo.value <= hi.value):
                return "({2} if ({0} > {2} or {1} > {2}) else ({1} if {0} < {1} else {0}))", (0, 1, 2)
        if op in ("add", "multiply") and node.dtype.kind == "b" and not b:  # numpy's True + True is True
            return ("({0} or {1})" if op == "add" else "({0} and {1})"), ()
        if op == "invert":
            return ("(not {0})" if node.dtype.kind == "b" else "(~{0})") if not b else "np.invert({0})", ()
        if op in _OPS:
            scalar, batch, named = _OPS[op]
            return (batch, ()) if b else (scalar, named)
        if op in _MATH:
            args = ", ".join(f"{{{i}}}" for i in range(len(node.args)))
            return (f"np.{op}({args})" if b else f"math.{_MATH[op]}({args})"), ()
        raise TraceError(f"np.{op} has no code template (see engine/plan/tracegen.py)")

    def uint64(self, node: Node) -> tuple[str, tuple[int, ...]] | None:
        """The template of a uint64 result where it differs from the float one (see the class)."""
        arrays = self.batch and _varies(node, self.varies)
        if node.op == "cast":
            if arrays:
                return "{0}.astype(np.uint64)", ()
            return ("np.uint64({0})" if self.uint64_typed else "int({0})"), ()
        if node.op in _WRAPPING and not arrays and not self.uint64_typed:
            return f"(({_WRAPPING[node.op]}) & {_MASK64})", ()
        if node.op not in _OPS or node.op in ("true_divide", "divide", "negative", "absolute", "square"):
            raise TraceError(f"np.{node.op} of uint64 values has no code template (engine/plan/tracegen.py)")
        return None

    def power(self, node: Node) -> tuple[str, tuple[int, ...]]:
        base, exp = node.args
        known = exp.value if exp.op == "lit" else None
        if self.batch:
            if known is not None and float(known) in POWER_SHORTCUTS and "scalar" not in node.attrs:
                # the interpreter's exponent is an (N, ...) array: numpy's general pow, no shortcut
                full = self.gen.bind_global("pw", np.full(self.gen.plan.n, float(known)))
                return f"np.power({{0}}, {full})", ()
            return "np.power({0}, {1})", ()
        if known is not None and float(known).is_integer() and abs(known) <= 64:
            k = int(known)
            if k == 2:
                return "({0} * {0})", (0,)
            if k == -1:
                return "(1.0 / {0})", ()
            return f"({{0}} ** {k})", ()
        if known == 0.5:
            return "math.sqrt({0})", ()
        return "math.pow({0}, {1})", ()


class _FunctionBody:
    """The generator interface `_Renderer` writes through, for the body of a helper function."""

    batch = False

    def __init__(self, uint64_typed: bool) -> None:
        self.uint64_typed, self.lines, self.counter = uint64_typed, [], 0

    def fresh(self) -> str:
        self.counter += 1
        return f"_h{self.counter}"

    def emit(self, code: str) -> None:
        self.lines.append("    " + code)


def gaussian_body(uint64_typed: bool) -> tuple[list[str], str]:
    """(lines, returned expression) of ``_gaussian(s, j, e)``: engine/model/noise.py's
    `normal_of_counters` traced on three uint64 arguments and written as scalar code (the C
    generator translates the same lines, engine/plan/ccode.py)."""
    s, j, e = (refs([name], (), np.uint64, 1, batched=False) for name in ("s", "j", "e"))
    cell = normal_of_counters(s, j, e).cells[()]
    body = _FunctionBody(uint64_typed)
    value = _Renderer(body, [cell]).render(cell)[0]
    return body.lines, value


def gaussian_source(uint64_typed: bool) -> str:
    """Source of ``_gaussian(s, j, e)`` (`gaussian_body`; for numba: typed and decorated)."""
    lines, value = gaussian_body(uint64_typed)
    head = '@_njit("float64(uint64, uint64, uint64)")\n' if uint64_typed else ""
    return f"{head}def _gaussian(s, j, e):\n" + "\n".join(lines) + f"\n    return {value}\n"


def gaussian_function(gen: Any) -> str:
    """The name generated code calls for a ``gaussian`` node (engine/model/noise.py): in batch
    code the numpy definition itself (bound as a global), in scalar code ``_gaussian``, whose
    source `gaussian_source` writes once per generator into ``gen.helpers`` (numba's module
    text includes it; scalar Python code gets it compiled into its globals)."""
    if gen.batch:
        gen.globals.setdefault("_normal_of_counters", normal_of_counters)
        return "_normal_of_counters"
    helpers = gen.__dict__.setdefault("helpers", {})
    if "_gaussian" not in helpers:
        typed = bool(getattr(gen, "uint64_typed", False))
        helpers["_gaussian"] = gaussian_source(typed)
        if not typed:
            namespace = {"math": math, "np": np}
            exec(compile(helpers["_gaussian"], "<blockrun _gaussian>", "exec"), namespace)
            gen.globals["_gaussian"] = namespace["_gaussian"]
    return "_gaussian"


def _inputs(gen: Any, nd: Any, what: str, n: int) -> tuple:
    plan = gen.plan
    if nd.kind == "host":
        a, b = gen.host_slices[nd.path]
        h = plan.inports[nd.path]
        return (refs([f"HOST[{j}]" for j in range(a, b)], h.shape, NUMPY_DTYPES.get(h.dtype, np.float64), n),)
    ins = []
    for port, sid in zip(nd.block.input_ports(), nd.ins):
        s = plan.signals[sid]
        if what == "output" and not port.feedthrough:
            ins.append(None)  # not computed yet at this point, and not read by contract
        else:
            ins.append(refs(gen.sig_cells[sid], s.shape, NUMPY_DTYPES.get(s.dtype, np.float64), n))
    return tuple(ins)


def _result_cells(value: Any, shape: tuple, dtype: Any, n: int, where: str) -> list[Node]:
    if isinstance(value, np.ndarray) and value.ndim == len(shape) + 1:  # (N, *shape), e.g. np.zeros
        value = traced_param(value, n)
    cells, batched = _cells_of(value, n)
    target = ((1,) if batched else ()) + tuple(shape)
    try:
        flat = np.broadcast_to(cells, target).reshape(-1)
    except ValueError:
        raise TraceError(f"{where} has element shape {cells.shape[1 if batched else 0:]}, "
                         f"expected {tuple(shape)}") from None
    dt = np.dtype(dtype) if dtype is not None else None
    return [c if dt is None or c.dtype == dt else Traced(np.array([c], dtype=object), n).astype(dt).cells[0]
            for c in flat]


def untraced(gen: Any, nd: Any) -> str:
    """`nd.block.untraced_reason(nd.p)`, asked once per block of a generator."""
    cache = gen.__dict__.setdefault("_untraced", {})
    if nd.index not in cache:
        cache[nd.index] = nd.block.untraced_reason(nd.p)
    return cache[nd.index]


def derive(gen: Any, nd: Any, what: str, x_names: Sequence[str], t: str) -> dict[str, list[str]]:
    """The result cells of `nd`'s `what` (output, derivative, update, project), from a trace
    of the block's numpy method; raises `TraceError` naming the block if it cannot be traced.
    A block is traced once per generator and `what`, on placeholders for its state and the
    time, which each call names (the solver's stages differ only in those)."""
    traces = gen.__dict__.setdefault("_traces", {})
    nodes = traces.get((nd.index, what))
    if nodes is None:
        nodes = traces[(nd.index, what)] = _trace(gen, nd, what)
    n = gen.plan.n
    names = {f"\x00x{j}": name for j, name in enumerate(x_names)}
    names["\x00t"] = t
    r = _Renderer(gen, [c for cells in nodes.values() for c in cells], names)
    out = {key: [r.render(c)[0] for c in cells] for key, cells in nodes.items()}
    if gen.batch:  # every cell of a batch is an (N,) array, as numpy's results are
        for key, cells in nodes.items():
            out[key] = [text if _varies(c, {}) else f"np.full({n}, {text})" for c, text in zip(cells, out[key])]
    return out


def _trace(gen: Any, nd: Any, what: str) -> dict[str, list[Node]]:
    blk, plan = nd.block, gen.plan
    n = plan.n
    p = SimpleNamespace(**{k: traced_param(v, n) for k, v in vars(nd.p).items()})
    size = int(np.prod(nd.x_shape)) if nd.x_shape else 1
    x = refs([f"\x00x{j}" for j in range(size)], nd.x_shape, np.float64, n) if nd.x_shape is not None else None
    where = f"{nd.path} ({nd.type}).{what}"
    try:
        if what == "project":
            res = {"project": blk.project(x, p)}
        else:
            xd = None
            if nd.xd_shape is not None:
                a, b = gen.xd_slices[nd.index]
                xd = refs([f"XD[{j}]" for j in range(a, b)], nd.xd_shape, np.float64, n)
            tt = refs(["\x00t"], (), np.float64, n, batched=False)
            value = getattr(blk, what)(tt, _inputs(gen, nd, what, n), x, xd, p)
            if what == "output":
                value = (value,) if len(nd.outs) == 1 else value
                if not isinstance(value, tuple) or len(value) != len(nd.outs):
                    raise TraceError(f"gave {len(value)} results for {len(nd.outs)} outputs")
                res = {f"out{j}": v for j, v in enumerate(value)}
            else:
                res = {"dx" if what == "derivative" else "xd": value}
        shapes = {"project": nd.x_shape, "dx": nd.x_shape, "xd": nd.xd_shape}
        nodes: dict[str, list[Node]] = {}
        for key, value in res.items():
            if key.startswith("out"):
                s = plan.signals[nd.outs[int(key[3:])]]
                shape, dtype = s.shape, NUMPY_DTYPES.get(s.dtype)
            else:
                shape, dtype = shapes[key], np.float64
            nodes[key] = _result_cells(value, shape or (), dtype, n, f"the result {key}")
    except TraceError as exc:
        raise TraceError(f"{where}: {exc}; write it with traceable numpy (docs/extending.md) or "
                         f"declare not_traced = '<reason>' on the class") from exc
    except (TypeError, AttributeError, ValueError, IndexError) as exc:
        raise TraceError(f"{where} cannot be traced ({type(exc).__name__}: {exc}); write it with traceable "
                         f"numpy (docs/extending.md) or declare not_traced = '<reason>' on the class") from exc
    return nodes


def _varies(node: Node, memo: dict) -> bool:
    """Whether `node` reads a batch value (a signal, state or param column), not only literals and t."""
    got = memo.get(id(node))
    if got is None:
        if node.op == "ref":
            got = "unbatched" not in node.attrs
        else:
            got = node.op == "col" or any(_varies(a, memo) for a in node.args)
        memo[id(node)] = got
    return got


def probe(block: Any, p: Any) -> str:
    """"" if `block`'s output (after compile: shapes known) can be traced with params `p`,
    else why not: for a block whose traceability depends on what it computes (Expression)."""
    n = getattr(p, "batch_size", 1)
    tp = SimpleNamespace(**{k: traced_param(v, n) for k, v in vars(p).items()})
    u = tuple(refs([f"u{i}_{j}" for j in range(int(np.prod(s)) if s else 1)], s, np.float64, n)
              for i, s in enumerate(p.in_shapes))
    try:
        block.output(refs(["t"], (), np.float64, n, batched=False), u, None, None, tp)
    except (TraceError, TypeError, AttributeError, ValueError, IndexError) as exc:
        return str(exc)
    return ""
