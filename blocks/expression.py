"""The Expression block: a formula over named inputs, in the restricted expression language."""
from __future__ import annotations

import ast
import math
from typing import Any, Optional

import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator
from pydantic.json_schema import SkipJsonSchema

from blockrun.engine import Block, ParamsModel, Port, ShapeError, Vector, broadcast, lift, register
from blockrun.engine import expr as _expr
from blockrun.engine.params import field_error
from blockrun.blocks.arithmetic import cheap, fused_maximum, fused_minimum, fused_sign, scalar_power


def _names_in_order(e: _expr.Expr) -> list[str]:
    """Free names of an expression (not functions or constants) in order of first appearance."""
    found = sorted(((n.lineno, n.col_offset), n.id) for n in ast.walk(e.tree) if isinstance(n, ast.Name))
    out: list[str] = []
    for _, name in found:
        if name in e.names and name not in out:
            out.append(name)
    return out


class _ExpressionParams(ParamsModel):
    expression: str = Field(..., description="formula over the input names and the diagram's params, "
                                             "e.g. 'm * (g + a3) / (cos(phi) * cos(theta))'")
    ports: Optional[list[str]] = Field(
        None, description="input port names in order; default: the names in the expression that "
                          "are not params, in order of appearance")
    # Filled in by the validator from the diagram's params; not written by users.
    constant_names: SkipJsonSchema[list[str]] = Field(default_factory=list, exclude=True)
    constant_values: SkipJsonSchema[Vector] = Field(default_factory=list, exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _bind_params(cls, data: Any, info: ValidationInfo) -> Any:
        if not isinstance(data, dict):
            return data
        for key in ("constant_names", "constant_values"):
            if key in data:
                raise field_error(cls, key, f"'{key}' is computed from the diagram's params; do not set it")
        text = data.get("expression")
        if not isinstance(text, str):
            return data
        try:
            parsed = _expr.parse(text)
        except _expr.ExprError:
            return data  # reported, with its place, by the field validator below
        scope = (info.context or {}).get("scope")
        ports = data.get("ports")
        names = _names_in_order(parsed)
        if ports is not None:
            if not isinstance(ports, list) or not all(isinstance(p, str) for p in ports):
                raise field_error(cls, "ports", "ports must be a list of names")
            unknown_ports = [p for p in ports if p not in names]
            if unknown_ports:
                raise field_error(cls, "ports", f"port '{unknown_ports[0]}' does not appear in the expression")
            const = [n for n in names if n not in ports]
        else:
            const = [n for n in names if scope is not None and n in scope.raw]
        values = []
        for n in const:
            if scope is None or n not in scope.raw:  # only with ports given: else n would be a port
                raise field_error(cls, "ports", f"'{n}' is neither an input port nor a param of the diagram")
            v = np.asarray(scope.get(n), dtype=float)
            if v.ndim:
                raise field_error(cls, "expression", f"param '{n}' is a vector; Expression blocks take "
                                                     "scalar params")
            values.append(float(v))
        return dict(data, constant_names=const, constant_values=values)

    @field_validator("expression")
    @classmethod
    def _check_expression(cls, text: str) -> str:
        try:
            _expr.parse(text)
        except _expr.ExprError as exc:
            raise ValueError(exc.message + (f" ({exc.hint})" if exc.hint else "")) from None
        return text


# -- fused code ----------------------------------------------------------------------------------

_ARITH = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Mod: "%"}
_CMP = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
#: functions with the same meaning under `Emitter.f` (math.* in scalar mode, numpy's in batch)
_DIRECT = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "sqrt",
           "exp", "log", "log10", "abs", "hypot"}
_SCALE = {"deg": math.pi / 180.0, "rpm": 2.0 * math.pi / 60.0}  # as engine/expr.py's deg() and rpm()
_FIXED = frozenset(_expr.CONSTANTS) | {"True", "False"}


#: Python's parser refuses more than 200 nested parentheses on a line; the translation
#: recurses (a few frames a level) and nests parentheses about once a level
_MAX_NESTING = 190


def _depth(tree: ast.AST) -> int:
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        stack.extend((c, d + 1) for c in ast.iter_child_nodes(node))
    return deepest


def _nesting(code: str) -> int:
    depth = deepest = 0
    for ch in code:
        depth += ch in "(["
        depth -= ch in ")]"
        deepest = max(deepest, depth)
    return deepest


class _Unsupported(Exception):
    """A construct the translation does not reproduce: numpy's bool arithmetic (True + True is
    True, -True an error) and functions of bools (np.sin(True) is a float16)."""


class _Fused:
    """The fused code of a checked expression tree (engine/expr.py), one output element at a time.

    Subtrees of literals and pi/e/inf are evaluated once, at generation time, by the engine's own
    evaluator (so their value is numpy's). Operators keep numpy's meaning: ``%`` is Python's
    float modulo, which has np.mod's sign convention; ``a if c else b`` and ``and``/``or`` are lazy
    in scalar mode (the unused branch cannot raise, as numpy's would just be masked); a value used
    twice is named with an assignment expression ``(_vN := ...)`` where it is first evaluated.
    Subtrees that are the same for every element of a vector output are computed once.
    """

    def __init__(self, block: "Expression", e: Any, p: Any) -> None:
        self.e = e
        self.n = p.batch_size
        self.cells = {name: e.u(i) for i, name in enumerate(block._port_names)}
        self.ports = set(self.cells)
        for j, name in enumerate(block.params.constant_names):
            self.cells[name] = [e.c1(p.constant_values[:, j])]
        self.vector = {name for name, c in self.cells.items() if len(c) > 1}
        shape = block.out_shapes[0]
        self.size = int(np.prod(shape)) if shape else 1
        self.free: dict[int, frozenset] = {}
        self.kinds: dict[int, str] = {}
        self.folded: dict[int, Any] = {}
        self.hoisted: dict[int, str] = {}
        self.hoisting = False
        self.lines: list[str] = []  # locals to write before the output cells, once all is known

    # -- analysis (before any code is written) -----------------------------------------------

    def names(self, node: ast.AST) -> frozenset:
        """Free names (inputs and params) under `node`."""
        key = id(node)
        if key not in self.free:
            if isinstance(node, ast.Name):
                found = frozenset() if node.id in _FIXED else frozenset([node.id])
            else:
                found = frozenset().union(*[self.names(c) for c in ast.iter_child_nodes(node)
                                            if not (isinstance(node, ast.Call) and c is node.func)])
            self.free[key] = found
        return self.free[key]

    def fold(self, node: ast.AST) -> Any:
        """The value of a subtree without free names, computed as the interpreter does."""
        key = id(node)
        if key not in self.folded:
            try:
                with np.errstate(all="ignore"):
                    self.folded[key] = np.asarray(_expr.parse(ast.unparse(node))({}))
            except (TypeError, ValueError, ArithmeticError):  # e.g. True - True
                raise _Unsupported from None
        return self.folded[key]

    def kind(self, node: ast.AST) -> str:
        """'b' (bool) or 'f' (float) of a subtree's value; raises _Unsupported."""
        key = id(node)
        if key not in self.kinds:
            self.kinds[key] = self._kind(node)
        return self.kinds[key]

    def _kind(self, node: ast.AST) -> str:
        if not self.names(node):
            return "b" if self.fold(node).dtype == bool else "f"
        if isinstance(node, ast.Name):
            return "f"
        if isinstance(node, ast.UnaryOp):
            k = self.kind(node.operand)
            if isinstance(node.op, ast.USub) and k == "b":
                raise _Unsupported
            return "b" if isinstance(node.op, ast.Not) else k
        if isinstance(node, ast.BinOp):
            if self.kind(node.left) == self.kind(node.right) == "b":
                raise _Unsupported
            return "f"
        if isinstance(node, (ast.BoolOp, ast.Compare)):
            for c in ast.iter_child_nodes(node):
                if isinstance(c, ast.expr):
                    self.kind(c)
            return "b"
        if isinstance(node, ast.IfExp):
            self.kind(node.test)
            return "b" if self.kind(node.body) == self.kind(node.orelse) == "b" else "f"
        if isinstance(node, ast.Call):
            if any(self.kind(a) == "b" for a in node.args):
                raise _Unsupported
            return "f"
        raise _Unsupported  # parse() admits nothing else

    # -- code -----------------------------------------------------------------------------------

    def literal(self, value: Any) -> str:
        return self.e.c1(np.asarray(value).reshape(1))

    def reuse(self, code: str) -> tuple[str, str]:
        """(first, again): `code` where it is evaluated first, and its name for the other uses."""
        if cheap(code):
            return code, code
        name = self.e.tmp()
        return f"({name} := {code})", name

    def element(self, tree: ast.AST, j: int) -> str:
        code = self.value(tree, j, lazy=False)
        if self.kind(tree) == "b":
            code = f"np.asarray({code}, dtype=np.float64)" if self.e.batch else f"(1.0 if {code} else 0.0)"
        if self.e.batch and not (self.names(tree) & self.ports):
            code = f"np.full({self.n}, {code})"  # keep batch cells (N,) arrays, as numpy's
        return code

    def value(self, node: ast.AST, j: int, lazy: bool) -> str:
        free = self.names(node)
        if not free:
            v = self.fold(node)
            return self.literal(v if v.dtype == bool else v.astype(np.float64))
        if (self.size > 1 and not self.hoisting and not (free & self.vector)
                and not isinstance(node, ast.Name) and (self.e.batch or not lazy)):
            key = id(node)
            if key not in self.hoisted:  # the same for every element: once, as a local
                self.hoisting = True
                code = self.code(node, j, lazy)
                self.hoisting = False
                self.hoisted[key] = name = self.e.tmp()
                self.lines.append(f"{name} = {code}")
            return self.hoisted[key]
        return self.code(node, j, lazy)

    def code(self, node: ast.AST, j: int, lazy: bool) -> str:
        e = self.e
        if isinstance(node, ast.Name):
            cells = self.cells[node.id]
            return cells[j] if len(cells) > 1 else cells[0]
        if isinstance(node, ast.UnaryOp):
            a = self.value(node.operand, j, lazy)
            if isinstance(node.op, ast.Not):
                return e.logical("not", a)
            return f"(-{a})" if isinstance(node.op, ast.USub) else a
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, ast.Pow):
                return self.power(node, j, lazy)
            return f"({self.value(node.left, j, lazy)} {_ARITH[type(node.op)]} {self.value(node.right, j, lazy)})"
        if isinstance(node, ast.BoolOp):
            op = "and" if isinstance(node.op, ast.And) else "or"
            out = ""
            for i, v in enumerate(node.values):  # in scalar mode `and`/`or` give an operand: make it a bool
                c = self.value(v, j, lazy or i > 0)
                c = c if e.batch or self.kind(v) == "b" else f"({c} != 0.0)"
                out = c if i == 0 else e.logical(op, out, c)
            return out
        if isinstance(node, ast.Compare):
            ops = [_CMP[type(o)] for o in node.ops]
            terms = [self.value(t, j, lazy or i > 1) for i, t in enumerate([node.left, *node.comparators])]
            if not e.batch:  # a Python chain: the same truth value, each term evaluated once
                return "(" + " ".join([terms[0]] + [f"{o} {t}" for o, t in zip(ops, terms[1:])]) + ")"
            out, left = "", terms[0]
            for i, (o, right) in enumerate(zip(ops, terms[1:])):
                first, again = self.reuse(right) if i + 1 < len(ops) else (right, right)
                pair = f"({left} {o} {first})"
                out = pair if i == 0 else e.logical("and", out, pair)
                left = again
            return out
        if isinstance(node, ast.IfExp):
            return e.where(self.value(node.test, j, lazy), self.value(node.body, j, True),
                           self.value(node.orelse, j, True))
        if isinstance(node, ast.Call):
            return self.call(node, j, lazy)
        raise TypeError(f"unchecked expression node {type(node).__name__}")  # kind() rejects these

    def power(self, node: ast.BinOp, j: int, lazy: bool) -> str:
        e = self.e
        base = self.value(node.left, j, lazy)
        exp = self.value(node.right, j, lazy)
        known = None if self.names(node.right) else float(self.fold(node.right))
        if not e.batch:
            first, again = self.reuse(base) if known == 2.0 else (base, base)
            return scalar_power(again, known, exp, first)
        if known is None and not (self.names(node.right) & self.ports):
            # an (N,) array in the interpreter: numpy's scalar-exponent shortcuts do not apply
            exp = f"np.full({self.n}, {exp})"
        return f"np.power({base}, {exp})"

    def call(self, node: ast.Call, j: int, lazy: bool) -> str:
        e, name = self.e, node.func.id
        args = [self.value(a, j, lazy) for a in node.args]
        if name in _DIRECT:
            return f"{e.f(name)}({', '.join(args)})"
        if name in _SCALE:
            return f"({args[0]} * {self.literal(_SCALE[name])})"
        if name in ("floor", "ceil"):  # math.floor/ceil give ints
            return f"np.{name}({args[0]})" if e.batch else f"float(math.{name}({args[0]}))"
        if name == "sign":
            first, again = self.reuse(args[0]) if not e.batch else (args[0], args[0])
            return fused_sign(e, again, first)
        if name == "clip":
            if e.batch:
                return f"np.clip({', '.join(args)})"
            return self.extremum(fused_minimum, [self.extremum(fused_maximum, args[:2]), args[2]])
        if name in ("min", "max"):
            return self.extremum(fused_minimum if name == "min" else fused_maximum, args)
        raise TypeError(f"function {name} has no fused translation")

    def extremum(self, pick: Any, args: list) -> str:
        """Nested np.minimum/np.maximum, left to right (engine/expr.py's min/max and clip)."""
        out = args[0]
        for b in args[1:]:
            if self.e.batch:
                out = pick(self.e, out, b)
            else:
                (a1, a), (b1, b) = self.reuse(out), self.reuse(b)
                out = pick(self.e, a, b, a1, b1)
        return out


@register
class Expression(Block):
    """A formula over named inputs: ``out = f(in_a, in_b, ...)``, evaluated elementwise.

    The formula uses the restricted expression language of params (numbers, names,
    ``+ - * / ** %``, comparisons, ``a if c else b``, and the functions sin cos tan asin
    acos atan atan2 sqrt exp log abs min max deg rpm, ...); it is checked when the diagram
    is loaded and is never passed to ``eval``. Names that are diagram params are constants
    (bound at compile time, sweepable); the other names are the input ports, in order of
    first appearance (or as listed in `ports`).

    Ports: one float input per port name (scalar or vector; scalars broadcast) -> ``out``
    (float, the broadcast shape). Units: whatever the formula makes of its inputs'.
    Domain errors (sqrt of a negative, division by zero) give NaN or Inf, which the engine
    reports as a runtime fault naming this block.
    """

    example = {"expression": "k * a + b"}

    family = "expression"
    outputs = (Port("out"),)
    Params = _ExpressionParams

    def __init__(self, params: _ExpressionParams) -> None:
        super().__init__(params)
        self._expr = _expr.parse(params.expression)
        names = _names_in_order(self._expr)
        self._port_names = tuple(params.ports if params.ports is not None
                                 else [n for n in names if n not in params.constant_names])

    def input_ports(self):
        return tuple(Port(n) for n in self._port_names)

    def infer_shapes(self, in_shapes):
        if any(s is None for s in in_shapes):
            return [None]
        try:
            return [broadcast(*in_shapes)]
        except ValueError:
            desc = ", ".join(f"{n}: {s}" for n, s in zip(self._port_names, in_shapes))
            raise ShapeError(f"input shapes do not match ({desc})", port=self._port_names[0]) from None

    def output(self, t, u, x, xd, p):
        nd = len(self.out_shapes[0]) + 1
        env = {n: lift(v, nd) for n, v in zip(self._port_names, u)}
        for j, n in enumerate(self.params.constant_names):
            env[n] = lift(p.constant_values[:, j], nd)
        out = np.asarray(self._expr(env), dtype=np.float64)
        return np.broadcast_to(out, (p.batch_size, *self.out_shapes[0])).copy() if out.shape != (
            p.batch_size, *self.out_shapes[0]) else out

    def emit_output(self, e, p):
        if _depth(self._expr.tree) > _MAX_NESTING:
            return NotImplemented
        fused = _Fused(self, e, p)
        try:
            fused.kind(self._expr.tree)
        except _Unsupported:
            return NotImplemented  # bool arithmetic: the numpy method, called from the fused code
        cells = [fused.element(self._expr.tree, j) for j in range(fused.size)]
        if max(map(_nesting, cells + fused.lines)) > _MAX_NESTING:
            return NotImplemented  # a very long chain, e.g. a sum of 200 terms: Python's parser limit
        for line in fused.lines:
            e.line(line)
        e.out(0, cells)
