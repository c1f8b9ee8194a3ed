"""A restricted expression language for parameters and `Expression` blocks.

Expressions are parsed with :mod:`ast` and checked against a whitelist before
anything runs: numbers, names, ``+ - * / ** %``, comparisons, ``and``/``or``/
``not``, ``a if c else b`` and calls of the functions in `FUNCTIONS`. There is no
attribute access, subscript, lambda, comprehension, string or keyword argument,
and ``eval`` is never used: a checked tree is turned into nested closures.
Every number is a float64 and every operation is numpy's, so an expression works
on scalars and on arrays with a leading batch axis alike, and ``9**9**9`` is an
overflow, not a hang.
"""
from __future__ import annotations

import ast
import functools
import keyword
import math
import re
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from . import limits



class ExprError(ValueError):
    """A malformed or forbidden expression; `col` is the 0-based offset in the source."""

    def __init__(self, message: str, col: int = 0, hint: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.col = col
        self.hint = hint


def _minmax(reducer: Callable) -> Callable:
    def fn(*args: Any) -> Any:
        out = args[0]
        for a in args[1:]:
            out = reducer(out, a)
        return out
    return fn


_DEG = math.pi / 180.0
_RPM = 2.0 * math.pi / 60.0

#: name -> (function, minimum arity, maximum arity)
FUNCTIONS: dict[str, tuple[Callable, int, int]] = {
    "sin": (np.sin, 1, 1), "cos": (np.cos, 1, 1), "tan": (np.tan, 1, 1),
    "asin": (np.arcsin, 1, 1), "acos": (np.arccos, 1, 1), "atan": (np.arctan, 1, 1),
    "atan2": (np.arctan2, 2, 2), "sinh": (np.sinh, 1, 1), "cosh": (np.cosh, 1, 1),
    "tanh": (np.tanh, 1, 1), "sqrt": (np.sqrt, 1, 1), "exp": (np.exp, 1, 1),
    "log": (np.log, 1, 1), "log10": (np.log10, 1, 1), "abs": (np.abs, 1, 1),
    "sign": (np.sign, 1, 1), "floor": (np.floor, 1, 1), "ceil": (np.ceil, 1, 1),
    "hypot": (np.hypot, 2, 2), "clip": (np.clip, 3, 3),
    "min": (_minmax(np.minimum), 1, 16), "max": (_minmax(np.maximum), 1, 16),
    "deg": (lambda x: x * _DEG, 1, 1), "rpm": (lambda x: x * _RPM, 1, 1),
}
#: Predefined constants.
CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e, "inf": math.inf}

_BINOPS: dict[type, Callable] = {
    ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply,
    ast.Div: np.true_divide, ast.Pow: np.power, ast.Mod: np.mod,
}
_CMPOPS: dict[type, Callable] = {
    ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater,
    ast.GtE: np.greater_equal, ast.Eq: np.equal, ast.NotEq: np.not_equal,
}
_OPNAMES = {ast.FloorDiv: "//", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|",
            ast.BitXor: "^", ast.LShift: "<<", ast.RShift: ">>", ast.Invert: "~",
            ast.Is: "is", ast.IsNot: "is not", ast.In: "in", ast.NotIn: "not in"}


@dataclass(frozen=True)
class Expr:
    """A checked expression: call it with a mapping of its free `names` to values."""

    source: str
    tree: ast.expr = field(repr=False, compare=False)
    names: frozenset
    _fn: Callable = field(repr=False, compare=False)
    #: operations in the tree: the cost of one evaluation, per element
    nodes: int = 1

    def __call__(self, env: Mapping[str, Any]) -> Any:
        return self._fn(env)

    def __reduce__(self) -> tuple:
        """Pickled as its text, checked again when read back (its function is a closure): with
        no limits, which it passed when it was made (a compile cache entry, a Dask task)."""
        return (_reparsed, (self.source,))


def _reparsed(source: str) -> "Expr":
    return _parse(source.strip(), sys.maxsize, sys.maxsize, sys.maxsize)


def _describe(node: ast.AST) -> str:
    kinds = {ast.Attribute: "attribute access ('.')", ast.Subscript: "subscripts ('[...]')",
             ast.Lambda: "lambda", ast.ListComp: "comprehensions", ast.GeneratorExp: "comprehensions",
             ast.SetComp: "comprehensions", ast.DictComp: "comprehensions", ast.List: "lists",
             ast.Tuple: "tuples", ast.Dict: "dicts", ast.Set: "sets", ast.JoinedStr: "strings",
             ast.Starred: "'*' unpacking", ast.NamedExpr: "':=' assignment", ast.Await: "await",
             ast.Yield: "yield", ast.Slice: "slices"}
    return kinds.get(type(node), type(node).__name__)


class _Checker:
    def __init__(self, source: str, max_nodes: int) -> None:
        self.source = source
        self.count = 0
        self.max_nodes = max_nodes
        self.names: set[str] = set()
        self.constants: set[int] = set()  # id() of the checked nodes that use no names

    def _is_constant(self, node: ast.AST) -> bool:
        """True if `node` uses no names but the predefined constants (pi, e, inf), from what its
        children were found to be when they were checked (one pass: linear in the tree's size)."""
        if isinstance(node, ast.Constant):
            return True
        if isinstance(node, ast.Name):
            return node.id in CONSTANTS
        parts = node.args if isinstance(node, ast.Call) else \
            [c for c in ast.iter_child_nodes(node) if isinstance(c, ast.expr)]
        return all(id(c) in self.constants for c in parts)

    def fail(self, node: ast.AST, message: str, hint: str = "") -> ExprError:
        return ExprError(message, getattr(node, "col_offset", 0), hint)

    def _folded(self, node: ast.AST, fn: Callable) -> Callable:
        """`fn`, or its value when `node` uses no names: a constant part such as 9**9**9 is
        evaluated (and refused) where it is written, also inside an Expression block, instead
        of turning into inf at run time."""
        if not self._is_constant(node):
            return fn
        try:
            with np.errstate(all="raise"):
                value = fn({})
        except FloatingPointError as exc:
            what = str(exc).replace("encountered in ", "in ")
            raise self.fail(node, f"the constant part '{ast.unparse(node)}' cannot be evaluated: {what}",
                            "parts without names are computed when the diagram is loaded; check the "
                            "formula") from None
        except (OverflowError, ZeroDivisionError, ValueError) as exc:
            raise self.fail(node, f"the constant part '{ast.unparse(node)}' cannot be evaluated: {exc}") from None
        return lambda env: value

    def compile(self, node: ast.AST) -> Callable:
        fn = self._compile(node)
        if self._is_constant(node):
            self.constants.add(id(node))
        return fn

    def _compile(self, node: ast.AST) -> Callable:
        self.count += 1
        if self.count > self.max_nodes:
            raise self.fail(node, f"expression is too large (more than {self.max_nodes} operations)",
                            "split it across several params; " + limits.how_to_raise("expr_nodes"))
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool):
                b = np.bool_(v)
                return lambda env: b
            if isinstance(v, (int, float)):
                if isinstance(v, int) and abs(v) > 10**308:
                    raise self.fail(node, "number is too large")
                f = np.float64(v)
                return lambda env: f
            raise self.fail(node, f"{type(v).__name__} constants are not allowed in expressions",
                            "expressions are numeric: numbers, names, operators and functions")
        if isinstance(node, ast.Name):
            name = node.id
            if name.startswith("_"):
                raise self.fail(node, f"name '{name}' is not allowed (names may not start with '_')")
            if name in FUNCTIONS:
                raise self.fail(node, f"'{name}' is a function; call it, as in {name}(x)")
            if name in CONSTANTS:
                c = np.float64(CONSTANTS[name])
                return lambda env: c
            if name in ("True", "False"):
                b = np.bool_(name == "True")
                return lambda env: b
            self.names.add(name)
            return lambda env: env[name]
        if isinstance(node, ast.UnaryOp):
            arg = self.compile(node.operand)
            if isinstance(node.op, ast.USub):
                return self._folded(node, lambda env: np.negative(arg(env)))
            if isinstance(node.op, ast.UAdd):
                return arg
            if isinstance(node.op, ast.Not):
                return lambda env: np.logical_not(arg(env))
            raise self.fail(node, f"operator '{_OPNAMES.get(type(node.op), '?')}' is not allowed")
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                raise self.fail(node, f"operator '{_OPNAMES.get(type(node.op), '?')}' is not allowed",
                                "use + - * / ** %")
            left, right = self.compile(node.left), self.compile(node.right)
            return self._folded(node, lambda env: op(left(env), right(env)))
        if isinstance(node, ast.BoolOp):
            parts = [self.compile(v) for v in node.values]
            combine = np.logical_and if isinstance(node.op, ast.And) else np.logical_or

            def boolop(env: Mapping[str, Any]) -> Any:
                out = parts[0](env)
                for p in parts[1:]:
                    out = combine(out, p(env))
                return out
            return boolop
        if isinstance(node, ast.Compare):
            ops = []
            for o in node.ops:
                fn = _CMPOPS.get(type(o))
                if fn is None:
                    raise self.fail(node, f"comparison '{_OPNAMES.get(type(o), '?')}' is not allowed")
                ops.append(fn)
            terms = [self.compile(node.left)] + [self.compile(c) for c in node.comparators]

            def compare(env: Mapping[str, Any]) -> Any:
                vals = [t(env) for t in terms]
                out = ops[0](vals[0], vals[1])
                for i in range(1, len(ops)):
                    out = np.logical_and(out, ops[i](vals[i], vals[i + 1]))
                return out
            return compare
        if isinstance(node, ast.IfExp):
            cond, a, b = self.compile(node.test), self.compile(node.body), self.compile(node.orelse)
            return lambda env: np.where(cond(env), a(env), b(env))
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                raise self.fail(node, "only the listed functions can be called",
                                "functions: " + ", ".join(sorted(FUNCTIONS)))
            name = node.func.id
            if name not in FUNCTIONS:
                import difflib
                near = difflib.get_close_matches(name, FUNCTIONS, n=1)
                hint = f"did you mean '{near[0]}'?" if near else "functions: " + ", ".join(sorted(FUNCTIONS))
                raise self.fail(node, f"unknown function '{name}'", hint)
            if node.keywords:
                raise self.fail(node, f"{name}() takes no keyword arguments")
            fn, lo, hi = FUNCTIONS[name]
            if not lo <= len(node.args) <= hi:
                want = str(lo) if lo == hi else f"{lo} to {hi}"
                raise self.fail(node, f"{name}() takes {want} argument{'s' if hi > 1 else ''}, "
                                      f"got {len(node.args)}")
            args = [self.compile(a) for a in node.args]
            if len(args) == 1:
                a0 = args[0]
                return self._folded(node, lambda env: fn(a0(env)))
            return self._folded(node, lambda env: fn(*[a(env) for a in args]))
        raise self.fail(node, f"{_describe(node)} {'is' if not _describe(node).endswith('s') else 'are'}"
                              " not allowed in expressions",
                        "expressions are numeric: numbers, names, + - * / ** %, comparisons and functions")


#: YAML 1.1's base-60 numbers (1:30 is 90): text in YAML 1.2, so they reach expressions
_BASE60 = re.compile(r"^[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?$")


def _refuse_base60(text: str) -> None:
    """Raise a kinder message than 'invalid syntax' for a YAML 1.1 base-60 number (1:30)."""
    if not _BASE60.match(text) or len(text) > 100:
        return
    sign = -1 if text.startswith("-") else 1
    value = 0.0
    for part in text.lstrip("+-").replace("_", "").split(":"):
        value = value * 60 + float(part)
    spelled = f"{sign * value:.15g}"
    raise ExprError(f"'{text}' is not a number: YAML 1.2 reads it as text (YAML 1.1 reads it as {spelled}, "
                    "base 60)", 0, f"write {spelled}")


#: a number with a unit word after it (1ms, 10 ms, 30 deg, 5 m/s): people type units; blockrun's
#: numbers are SI values with no unit written
_NUMBER_WITH_UNIT = re.compile(r"^([-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?)\s*"
                               r"([A-Za-z\u00b0\u00b5\u03bc\u2126%][A-Za-z0-9\u00b0\u00b5\u00b2\u00b3/^*._-]*)$")
#: the same inside an expression: a number not part of a name, then a word (units end at a space,
#: an operator or a bracket)
_UNIT_FRAGMENT = re.compile(r"(?<![A-Za-z0-9_.])([0-9]+(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?)[ \t]*"
                            r"([A-Za-z\u00b0\u00b5\u03bc\u2126%][A-Za-z0-9\u00b0\u00b5\u00b2\u00b3_]*)")
#: unit word -> (factor to the SI value blockrun wants, SI unit); angles and rpm have functions
_UNIT_FACTORS: dict[str, tuple[float, str]] = {
    "s": (1.0, "s"), "sec": (1.0, "s"), "ms": (1e-3, "s"), "us": (1e-6, "s"), "\u00b5s": (1e-6, "s"),
    "\u03bcs": (1e-6, "s"), "ns": (1e-9, "s"), "min": (60.0, "s"), "h": (3600.0, "s"),
    "m": (1.0, "m"), "mm": (1e-3, "m"), "cm": (1e-2, "m"), "km": (1e3, "m"),
    "kg": (1.0, "kg"), "g": (1e-3, "kg"), "Hz": (1.0, "Hz"), "kHz": (1e3, "Hz"),
    "rad": (1.0, "rad"), "N": (1.0, "N"), "V": (1.0, "V"), "A": (1.0, "A"), "W": (1.0, "W"),
    "m/s": (1.0, "m/s"), "m/s^2": (1.0, "m/s^2"), "m/s2": (1.0, "m/s^2"), "rad/s": (1.0, "rad/s"),
    "Nm": (1.0, "N*m"), "N*m": (1.0, "N*m"), "%": (1e-2, "as a fraction"),
}
_UNIT_FUNCTIONS = {"deg": "deg", "degree": "deg", "degrees": "deg", "\u00b0": "deg", "rpm": "rpm"}


def _refuse_number_with_unit(text: str) -> None:
    """Raise a message that says what to write for a number typed with a unit (1ms, 30 deg)."""
    if len(text) > 2000:
        return
    m = _NUMBER_WITH_UNIT.match(text)
    if m is None:  # inside a longer expression: 2 * 10ms, max(x, 1 s)
        m = next((f for f in _UNIT_FRAGMENT.finditer(text) if not keyword.iskeyword(f.group(2))), None)
    if m is None or keyword.iskeyword(m.group(2)):
        return
    number, word = m.groups()
    text = m.group(0).strip()
    said = f"'{text}' is a number with a unit"
    rule = "numbers in blockrun are SI values with no unit written (seconds, metres, radians, kg)"
    if word in _UNIT_FUNCTIONS:
        fn = _UNIT_FUNCTIONS[word]
        raise ExprError(f"{said}: {rule}", 0, f"write {fn}({number}): {fn}() converts to "
                        + ("radians" if fn == "deg" else "rad/s"))
    if word in _UNIT_FACTORS:
        factor, si = _UNIT_FACTORS[word]
        value = f"{float(number) * factor:.15g}"
        phrase = si if si.startswith("as ") else f"in {si}"
        hint = f"write {value}" + ("" if value == number.lstrip("+") else f" ({number} {word} {phrase})")
        raise ExprError(f"{said}: {rule}", 0, hint)
    if word in CONSTANTS or word.isidentifier():
        raise ExprError(f"'{text}' is a number followed by the name '{word}'", 0,
                        f"multiplication is written with '*': {number}*{word}; and if '{word}' is a unit: "
                        f"{rule}, angles as deg(30)")
    raise ExprError(f"{said}: {rule}", 0, "write the SI value alone; angles as deg(30), speeds as rpm(1000)")


def parse(source: str) -> Expr:
    """Check `source` and return an `Expr`; raise `ExprError` if it is not allowed.

    Checked expressions are immutable and cached by their text and the limits they were checked
    under, so a file that repeats one expression (YAML aliases, thousands of blocks) checks it once."""
    if not isinstance(source, str):
        raise ExprError("an expression must be a string")
    text = source.strip()
    if not text:
        raise ExprError("empty expression")
    return _parse(text, limits.get("expr_length"), limits.get("expr_parens"), limits.get("expr_nodes"))


@functools.lru_cache(maxsize=4096)
def _parse(text: str, max_length: int, max_parens: int, max_nodes: int) -> Expr:
    if len(text) > max_length:
        raise ExprError(f"expression is longer than {max_length:,} characters", 0,
                        "split it across several params; " + limits.how_to_raise("expr_length"))
    depth = 0
    for i, ch in enumerate(text):
        depth += ch in "([{"
        depth -= ch in ")]}"
        if depth > max_parens:
            raise ExprError(f"expression nests more than {max_parens} parentheses deep", i,
                            limits.how_to_raise("expr_parens"))
    bad = next((i for i, ch in enumerate(text) if not ch.isascii()), None)
    if bad is not None:  # Python would read 'θ' as a name and the ligature 'ﬁ' as 'fi'
        _refuse_number_with_unit(text)  # 30°, 5 µs
        raise ExprError(f"the character {text[bad]!r} (U+{ord(text[bad]):04X}) is not allowed in an "
                        "expression", bad, "names are ASCII identifiers: letters, digits and '_'")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        _refuse_base60(text)
        _refuse_number_with_unit(text)
        col = max((exc.offset or 1) - 1, 0)
        raise ExprError(f"invalid expression: {exc.msg}", col) from None
    except (MemoryError, RecursionError):
        raise ExprError("expression nests too deeply to parse", 0, "split it across several params") from None
    except ValueError:
        raise ExprError("invalid expression") from None
    checker = _Checker(text, max_nodes)
    try:
        fn = checker.compile(tree.body)
    except RecursionError:  # checking recurses once per level: reachable only with a raised expr_nodes
        raise ExprError("expression nests too deeply to check", 0, "split it across several params") from None
    return Expr(text, tree.body, frozenset(checker.names), fn, checker.count)




def evaluate(expr: Expr, env: Mapping[str, Any]) -> Any:
    """Evaluate with floating-point errors raised (for parameters, not for signals)."""
    try:
        with np.errstate(all="raise"):
            return expr(env)
    except FloatingPointError as exc:
        what = str(exc).replace("encountered in ", "in ")
        raise ExprError(f"cannot evaluate '{expr.source}': {what}") from None
    except (OverflowError, ZeroDivisionError) as exc:
        raise ExprError(f"cannot evaluate '{expr.source}': {exc}") from None
    except ValueError as exc:  # e.g. shapes that do not broadcast
        raise ExprError(f"cannot evaluate '{expr.source}': {exc}") from None
    except TypeError as exc:  # e.g. arithmetic on a boolean: -true
        raise ExprError(f"cannot evaluate '{expr.source}': {exc}".split(", use ")[0],
                        hint="booleans (true/false) take 'not', 'and', 'or'; use 1 and 0 for numbers") from None
