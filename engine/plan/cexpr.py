"""Scalar fused code (Python) translated to C99, line by line, with the types of Python.

The C generator (engine/plan/ccode.py) writes the same straight-line scalar code as the
fused backend (engine/plan/codegen.py, engine/plan/tracegen.py) and translates it here, so
that the C computes what the Python computes, operation by operation, in the same order and
in the same IEEE double arithmetic (the same libm functions: Python's math module calls the
C library). Each local gets the C type of the Python value it holds: ``double`` for a float,
``int64_t`` for an int, ``bool`` for a bool, ``uint64_t`` for the counters of the noise hash
(engine/model/noise.py: Python ints kept in [0, 2**64) by ``& (2**64 - 1)`` after every +, -,
* and <<, which C's uint64_t arithmetic does by itself) (`Types`); Python's semantics are
kept where C's differ: ``/`` always divides doubles, ``//`` and ``%`` floor (helpers `br_*` in `PRELUDE`),
``int(x)`` of a NaN or an out-of-range float gives INT64_MIN as numpy's cast does (Python
raises there, and the fused backend then does the step on the interpreter, whose numpy
gives INT64_MIN), ``round(x)`` of a float rounds half to even as Python's round does.
``_gaussian(s, j, e)`` calls the noise draw `ccode` writes as ``br_gaussian``;
``_u64_bits(P[j])`` and ``_i64_bits(P[j])`` read an integer a batch keeps in the bits of a cell
of P. A construct without a C form raises `CTranslateError` with its text.
"""
from __future__ import annotations

import ast
from typing import Callable

#: C type of each Python scalar kind: b(ool) < i(nt) < u(int64, a hash counter) < f(loat)
CTYPE = {"b": "bool", "i": "int64_t", "u": "uint64_t", "f": "double"}
_RANK = {"b": 0, "i": 1, "u": 2, "f": 3}

#: math functions that are the C library's of the same name (float -> float)
_LIBM = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "sqrt", "exp",
         "expm1", "log", "log1p", "log10", "log2", "hypot", "fmod", "floor", "ceil", "pow", "fabs"}

#: The helpers every generated C file starts with (after the includes): Python's floor
#: division and modulo (CPython's float_divmod and long_divmod, numpy's for a zero divisor of
#: ints: 0), int() of a float as numpy's cast gives it, abs and power of ints.
PRELUDE = r"""
static inline uint64_t br_u64_at(const double *cell) {     /* the integer kept in a double's bits */
    uint64_t u;
    memcpy(&u, cell, sizeof u);
    return u;
}
static inline double br_fmod(double a, double b) {          /* Python's a % b of floats */
    double m;
    if (b == 0.0) return NAN;
    m = fmod(a, b);
    if (m != 0.0) { if ((b < 0.0) != (m < 0.0)) m += b; }
    else m = copysign(0.0, b);
    return m;
}
static inline double br_floordiv(double a, double b) {      /* Python's a // b of floats */
    double m, div, f;
    if (b == 0.0) return a / b;                               /* numpy: +-inf or nan */
    m = fmod(a, b);
    div = (a - m) / b;
    if (m != 0.0 && ((b < 0.0) != (m < 0.0))) div -= 1.0;
    if (div != 0.0) { f = floor(div); if (div - f > 0.5) f += 1.0; div = f; }
    else div = copysign(0.0, a / b);
    return div;
}
static inline int64_t br_ifloordiv(int64_t a, int64_t b) {  /* Python's a // b of ints */
    int64_t q;
    if (b == 0) return 0;
    if (b == -1) return (int64_t)(0u - (uint64_t)a);
    q = a / b;
    if ((a % b != 0) && ((a < 0) != (b < 0))) q -= 1;
    return q;
}
static inline int64_t br_imod(int64_t a, int64_t b) {       /* Python's a % b of ints */
    int64_t m;
    if (b == 0 || b == -1) return 0;
    m = a % b;
    if (m != 0 && ((m < 0) != (b < 0))) m += b;
    return m;
}
static inline int64_t br_f2i(double v) {                    /* int(v), numpy's cast for nan/inf */
    if (!(v > -9223372036854775808.0 && v < 9223372036854775808.0)) return INT64_MIN;
    return (int64_t)v;
}
static inline int64_t br_round(double v) {                 /* round(v): nearest, half to even */
    return br_f2i(nearbyint(v));                              /* (the default rounding mode) */
}
static inline int64_t br_iabs(int64_t v) { return v < 0 ? (int64_t)(0u - (uint64_t)v) : v; }
static inline int64_t br_ipow(int64_t b, int64_t e) {       /* b ** e of ints, e >= 0 */
    uint64_t r = 1u, x = (uint64_t)b;
    while (e > 0) { if (e & 1) r *= x; x *= x; e >>= 1; }
    return (int64_t)r;
}
"""


class CTranslateError(ValueError):
    """A line of generated Python with no C translation (the message quotes it)."""


def join(a: str, b: str) -> str:
    return a if _RANK[a] >= _RANK[b] else b


def double_literal(value: float) -> str:
    """A C double literal that round-trips `value` (repr is the shortest that does)."""
    if value != value:
        return "NAN"
    if value in (float("inf"), float("-inf")):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    text = repr(float(value))
    if not any(c in text for c in ".en"):
        text += ".0"
    return f"({text})" if text.startswith("-") else text


class Types(dict):
    """name -> kind ('b', 'i', 'f') of the locals of one C function; `fixed` names (the
    function's arrays and arguments) are read, never declared."""

    def __init__(self, fixed: dict[str, str]) -> None:
        super().__init__()
        self.fixed = dict(fixed)

    def kind(self, name: str) -> str:
        if name in self.fixed:
            return self.fixed[name]
        if name in self:
            return self[name]
        raise CTranslateError(f"the name {name!r} is not defined in the C code")


#: the state and I/O arrays of the C functions (double *; P: parameters read at run time, FMU export)
ARRAYS = ("X", "XD", "H", "HOST", "R", "S", "P")


class _Expr:
    """Translates one Python expression; `expr(node)` gives (C text, kind)."""

    def __init__(self, types: Types) -> None:
        self.types = types

    def expr(self, node: ast.expr) -> tuple[str, str]:
        method: Callable | None = getattr(self, f"_{type(node).__name__}", None)
        if method is None:
            raise CTranslateError(f"no C for {ast.unparse(node)!r}")
        return method(node)

    def _Constant(self, node: ast.Constant) -> tuple[str, str]:
        v = node.value
        if isinstance(v, bool):
            return ("true" if v else "false"), "b"
        if isinstance(v, int):
            if 2**63 <= v < 2**64:  # a uint64 constant of the noise hash
                return f"UINT64_C({v})", "u"
            if not -2**63 <= v < 2**63:
                raise CTranslateError(f"the integer {v} does not fit in int64")
            return (f"INT64_C({v})" if abs(v) > 2**31 - 1 else str(v)), "i"
        if isinstance(v, float):
            return double_literal(v), "f"
        raise CTranslateError(f"no C for the constant {v!r}")

    def _Name(self, node: ast.Name) -> tuple[str, str]:
        if node.id == "_nan":
            return "NAN", "f"
        if node.id == "_inf":
            return "INFINITY", "f"
        return node.id, self.types.kind(node.id)

    def _Subscript(self, node: ast.Subscript) -> tuple[str, str]:
        index, ikind = self.expr(node.slice)
        if ikind == "f":
            raise CTranslateError(f"a float index in {ast.unparse(node)!r}")
        if isinstance(node.value, ast.Name) and node.value.id in ARRAYS:
            return f"{node.value.id}[{index}]", "f"
        if isinstance(node.value, ast.Tuple):  # a table lookup (Timeline, Joystick script)
            items = [self.expr(e) for e in node.value.elts]
            kind = "b"
            for _, k in items:
                kind = join(kind, k)
            cells = ", ".join(text for text, _ in items)
            return f"(({CTYPE[kind]}[]){{{cells}}})[{index}]", kind
        raise CTranslateError(f"no C for {ast.unparse(node)!r}")

    def _BinOp(self, node: ast.BinOp) -> tuple[str, str]:
        (a, ka), (b, kb) = self.expr(node.left), self.expr(node.right)
        op = type(node.op)
        ints = ka != "f" and kb != "f"
        unsigned = "u" in (ka, kb)
        if op in (ast.Add, ast.Sub, ast.Mult):
            sign = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*"}[op]
            return f"({a} {sign} {b})", (("u" if unsigned else "i") if ints else "f")
        if op in (ast.LShift, ast.RShift) and unsigned and ints:  # Python's, of values in [0, 2**64)
            return f"({a} {'<<' if op is ast.LShift else '>>'} {b})", "u"
        if unsigned and op not in (ast.Div, ast.BitAnd, ast.BitOr, ast.BitXor):
            raise CTranslateError(f"no C for {ast.unparse(node)!r} of uint64 values")
        if op is ast.Div:
            return f"((double)({a}) / (double)({b}))", "f"
        if op is ast.FloorDiv:
            return (f"br_ifloordiv({a}, {b})", "i") if ints else (f"br_floordiv({a}, {b})", "f")
        if op is ast.Mod:
            return (f"br_imod({a}, {b})", "i") if ints else (f"br_fmod({a}, {b})", "f")
        if op is ast.Pow:
            if ints and isinstance(node.right, ast.Constant) and node.right.value >= 0:
                return f"br_ipow({a}, {b})", "i"
            return f"pow({a}, {b})", "f"
        if op in (ast.BitAnd, ast.BitOr, ast.BitXor) and ints:
            sign = {ast.BitAnd: "&", ast.BitOr: "|", ast.BitXor: "^"}[op]
            return f"({a} {sign} {b})", ("b" if ka == kb == "b" else "u" if unsigned else "i")
        raise CTranslateError(f"no C for {ast.unparse(node)!r}")

    def _UnaryOp(self, node: ast.UnaryOp) -> tuple[str, str]:
        a, ka = self.expr(node.operand)
        if isinstance(node.op, ast.USub):
            return f"(-{a})", ("i" if ka == "b" else ka)
        if isinstance(node.op, ast.UAdd):
            return a, ka
        if isinstance(node.op, ast.Not):
            return f"(!{a})", "b"
        if isinstance(node.op, ast.Invert) and ka == "u":
            return f"(~{a})", "u"
        if isinstance(node.op, ast.Invert) and ka != "f":
            return f"(~(int64_t){a})", "i"
        raise CTranslateError(f"no C for {ast.unparse(node)!r}")

    def _BoolOp(self, node: ast.BoolOp) -> tuple[str, str]:
        items = [self.expr(v) for v in node.values]
        if all(k == "b" for _, k in items):
            sign = " && " if isinstance(node.op, ast.And) else " || "
            return "(" + sign.join(t for t, _ in items) + ")", "b"
        # Python's `a and b` is b if a is true, else a (`or`: a if a is true, else b)
        text, kind = items[-1]
        for t, k in reversed(items[:-1]):
            kind = join(kind, k)
            text = f"({t} ? {text} : {t})" if isinstance(node.op, ast.And) else f"({t} ? {t} : {text})"
        return text, kind

    def _Compare(self, node: ast.Compare) -> tuple[str, str]:
        signs = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
        left = self.expr(node.left)[0]
        parts = []
        for op, right in zip(node.ops, node.comparators):
            if type(op) not in signs:
                raise CTranslateError(f"no C for {ast.unparse(node)!r}")
            r = self.expr(right)[0]
            parts.append(f"({left} {signs[type(op)]} {r})")
            left = r
        return (parts[0] if len(parts) == 1 else "(" + " && ".join(parts) + ")"), "b"

    def _IfExp(self, node: ast.IfExp) -> tuple[str, str]:
        c = self.expr(node.test)[0]
        (a, ka), (b, kb) = self.expr(node.body), self.expr(node.orelse)
        return f"({c} ? {a} : {b})", join(ka, kb)

    def _Call(self, node: ast.Call) -> tuple[str, str]:
        if node.keywords:
            raise CTranslateError(f"no C for {ast.unparse(node)!r}")
        args = [self.expr(a) for a in node.args]
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id in ("math", "np"):
            name = f.attr
            if name == "isfinite" and len(args) == 1:
                return f"(isfinite({args[0][0]}) != 0)", "b"
            if name == "isnan" and len(args) == 1:
                return f"(isnan({args[0][0]}) != 0)", "b"
            if name in _LIBM:
                return f"{name}({', '.join(t for t, _ in args)})", "f"
        elif (isinstance(f, ast.Name) and f.id in ("_u64_bits", "_i64_bits") and len(node.args) == 1
              and isinstance(node.args[0], ast.Subscript)):  # a batch's integer param, stored in P's bits
            bits = f"br_u64_at(&{args[0][0]})"
            return (bits, "u") if f.id == "_u64_bits" else (f"((int64_t){bits})", "i")
        elif isinstance(f, ast.Name) and f.id == "_gaussian" and len(args) == 3:
            return "br_gaussian(" + ", ".join(f"(uint64_t)({t})" for t, _ in args) + ")", "f"
        elif isinstance(f, ast.Name) and len(args) == 1:
            (a, k), = args
            if f.id == "round" and k == "f":
                return f"br_round({a})", "i"
            if f.id == "abs" and k != "u":
                return {"f": (f"fabs({a})", "f"), "i": (f"br_iabs({a})", "i"), "b": (f"((int64_t){a})", "i")}[k]
            if f.id == "float":
                return f"((double)({a}))", "f"
            if f.id == "int":
                return (f"br_f2i({a})" if k == "f" else f"((int64_t)({a}))"), "i"
            if f.id == "bool":
                return f"(({a}) != 0)", "b"
        raise CTranslateError(f"no C for {ast.unparse(node)!r}")


def expression(text: str, types: Types) -> tuple[str, str]:
    """(C text, kind) of one Python expression."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise CTranslateError(f"cannot read {text!r}: {exc.msg}") from None
    return _Expr(types).expr(tree.body)


def comment(text: str) -> str:
    return "/* " + text.replace("*/", "* /") + " */"


def body(lines: list[str], types: Types, owners: list[str] | None = None) -> list[str]:
    """C statements of a function body from its Python lines (4 spaces an indent level):
    assignments, ``if COND:``/``else:`` blocks, comments and ``pass``. Assigned names get a
    kind in `types` (declare them with `declarations`). A line that cannot be translated
    raises `CTranslateError`, naming its owner (``owners[i]``, the block whose code it is)."""
    out: list[str] = []
    depth = 0
    base = None
    for i, line in enumerate(lines):
        stripped = line.strip()
        if not stripped or stripped == "pass":
            continue
        level = (len(line) - len(line.lstrip(" "))) // 4
        base = level if base is None else min(base, level)
        level -= base
        while depth > level:
            depth -= 1
            if stripped != "else:" or depth > level:
                out.append("    " * (depth + 1) + "}")
        pad = "    " * (level + 1)
        try:
            if stripped.startswith("#"):
                out.append(pad + comment(stripped[1:].strip()))
            elif stripped == "else:":
                out.append(pad + "} else {")
                depth += 1
            elif stripped.startswith("if ") and stripped.endswith(":"):
                out.append(pad + f"if ({expression(stripped[3:-1], types)[0]}) {{")
                depth += 1
            else:
                out.append(pad + _assign(stripped, types))
        except CTranslateError as exc:
            owner = owners[i] if owners else ""
            raise CTranslateError(f"{owner}: {exc}" if owner else str(exc)) from None
    while depth > 0:
        out.append("    " * depth + "}")
        depth -= 1
    return out


def _assign(text: str, types: Types) -> str:
    try:
        tree = ast.parse(text, mode="exec").body
    except SyntaxError as exc:
        raise CTranslateError(f"cannot read {text!r}: {exc.msg}") from None
    if len(tree) != 1 or not isinstance(tree[0], ast.Assign) or len(tree[0].targets) != 1:
        raise CTranslateError(f"no C for the statement {text!r}")
    target, value = tree[0].targets[0], tree[0].value
    rhs, kind = _Expr(types).expr(value)
    if isinstance(target, ast.Name):
        if target.id in types.fixed:
            raise CTranslateError(f"assigns the argument {target.id!r}")
        types[target.id] = join(types.get(target.id, kind), kind)
        return f"{target.id} = {rhs};"
    if isinstance(target, ast.Subscript) and isinstance(target.value, ast.Name) and target.value.id in ARRAYS:
        index, _ = _Expr(types).expr(target.slice)
        return f"{target.value.id}[{index}] = {rhs if kind == 'f' else f'(double)({rhs})'};"
    raise CTranslateError(f"no C for the statement {text!r}")


def declarations(types: Types) -> list[str]:
    """Declarations of the locals `body` found, one line per C type."""
    out = []
    for kind in ("f", "i", "u", "b"):
        names = sorted((n for n, k in types.items() if k == kind), key=_natural)
        for j in range(0, len(names), 12):
            out.append(f"    {CTYPE[kind]} {', '.join(names[j:j + 12])};")
    return out


def _natural(name: str) -> tuple:
    head = name.rstrip("0123456789_")
    digits = [int(p) for p in name[len(head):].split("_") if p.isdigit()]
    return (head, digits, name)


def function(signature: str, lines: list[str], fixed: dict[str, str], owners: list[str] | None = None,
             tail: list[str] = ()) -> str:
    """A C function `signature` whose body is `lines` (Python) translated, then `tail` (C).
    Translated until the kinds of the locals settle (a name assigned an int first and a float
    later is a double throughout)."""
    seed: dict[str, str] = {}
    for _ in range(4):
        types = Types(fixed)
        types.update(seed)
        stmts = body(lines, types, owners)
        if dict(types) == seed:
            break
        seed = dict(types)
    return "\n".join([signature + " {", *declarations(types), *stmts, *tail, "}"])
