"""Common subexpressions of batch code, computed once: `Reuse.line` rewrites each generated line.

In batch code every operation is a numpy call on (N,) arrays, so one done twice costs N
elements twice. Blocks are traced one at a time, so the same value is often computed by
several blocks: the controller's cos(phi) and the rigid body's cos(phi) of the same state
(through sensor, Demux and Mux copies), ``k * x`` for each of four identical cells of a Gain,
a bias added twice. This pass numbers values as the lines are emitted (a copy ``a = b`` gives
``a`` the value of ``b``) and replaces an expression whose value some name still holds by that
name. The same operation on the same values gives the same result bit for bit, so the
results do not change; only pure operations (arithmetic, comparisons, conditionals and the
numpy functions in `PURE`) are reused, and the generated code never writes into an array.

Only straight-line lines at the function's top level are rewritten; a line inside an ``if``
(a sampled block) reuses nothing and makes the names it assigns new values, and a store into
a state list (``XD[j] = ...``, ``H[j] = ...``) makes that list's reads new values.
"""
from __future__ import annotations

import ast
from typing import Any

#: numpy functions without side effects whose result depends only on their arguments
PURE = frozenset({
    "sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh", "sqrt",
    "exp", "expm1", "log", "log1p", "log10", "log2", "floor", "ceil", "hypot", "fmod", "isfinite",
    "abs", "fabs", "square", "clip", "where", "minimum", "maximum", "sign", "isnan", "power", "full",
    "logical_and", "logical_or", "logical_xor", "logical_not", "asarray",
})
_MISSING = object()
_BUILTINS = frozenset({"abs", "round", "int", "float", "bool", "min", "max"})


class Reuse:
    """Value numbers of one generated function's lines (`line` rewrites each as it is emitted)."""

    def __init__(self) -> None:
        self.numbers: dict[tuple, int] = {}  # an operation on value numbers -> its value number
        self.value: dict[str, int] = {}     # name -> the value number it holds now
        self.holder: dict[int, list] = {}   # value number -> the names that were given it
        self.epoch: dict[str, int] = {}     # list name -> stores into it so far
        self.fresh = 0
        self.assigned: set[str] = set()     # names this function assigns (the rest are globals/args)
        self._memo: dict[int, tuple] = {}   # id(node) -> (node, key) within one line

    def _number(self, parts: tuple) -> int:
        """The value number of `parts` (an operation on value numbers): one int per distinct
        value, so that keys stay small however deep the expressions they stand for."""
        return self.numbers.setdefault(parts, len(self.numbers))

    def _new(self) -> int:
        self.fresh += 1
        return self._number(("new", self.fresh))

    def _name_value(self, name: str) -> Any:
        return self.value[name] if name in self.value else self._number(("arg", name))

    def _key(self, node: ast.AST) -> Any:
        """A hashable key of `node`'s value, or None when it is not a pure expression (memoized
        per line: `_rewrite` asks for a node's key after its children's)."""
        found = self._memo.get(id(node), _MISSING)
        if found is _MISSING:
            found = self._memo[id(node)] = (node, self._compute_key(node))
        return found[1]

    def _compute_key(self, node: ast.AST) -> Any:
        if isinstance(node, ast.Name):
            return self._name_value(node.id)
        if isinstance(node, ast.Constant):
            return self._number(("const", type(node.value).__name__, repr(node.value)))
        parts: list[Any] = [type(node).__name__]
        if isinstance(node, ast.BinOp):
            parts += [type(node.op).__name__, self._key(node.left), self._key(node.right)]
        elif isinstance(node, ast.UnaryOp):
            parts += [type(node.op).__name__, self._key(node.operand)]
        elif isinstance(node, ast.Compare):
            parts += [tuple(type(o).__name__ for o in node.ops), self._key(node.left)]
            parts += [self._key(c) for c in node.comparators]
        elif isinstance(node, ast.BoolOp):
            parts += [type(node.op).__name__] + [self._key(v) for v in node.values]
        elif isinstance(node, ast.IfExp):
            parts += [self._key(node.test), self._key(node.body), self._key(node.orelse)]
        elif isinstance(node, ast.Tuple):
            parts += [self._key(e) for e in node.elts]
        elif isinstance(node, ast.Subscript):
            if isinstance(node.value, ast.Name) and node.value.id not in self.assigned:
                base = self._number(("list", node.value.id, self.epoch.get(node.value.id, 0)))
            else:
                base = self._key(node.value)
            parts += [base, self._key(node.slice)]
        elif isinstance(node, ast.Call) and not node.keywords and self._pure(node.func):
            parts += [ast.dump(node.func)] + [self._key(a) for a in node.args]
        else:
            return None
        return None if any(p is None for p in parts[1:]) else self._number(tuple(parts))

    def _pure(self, func: ast.AST) -> bool:
        if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
            return func.value.id == "np" and func.attr in PURE and "np" not in self.assigned
        return isinstance(func, ast.Name) and func.id in _BUILTINS and func.id not in self.assigned

    def _held(self, key: Any) -> str | None:
        """A name that holds the value `key` now (None: none does); names that were given
        other values since are dropped from the list."""
        names = self.holder.get(key)
        if not names:
            return None
        names[:] = [n for n in names if self.value.get(n) == key]
        return names[-1] if names else None

    def _rewrite(self, node: ast.AST) -> ast.AST:
        """`node` with every subexpression whose value a name holds replaced by that name."""
        if isinstance(node, (ast.Name, ast.Constant)):
            return node
        # children first (a replaced child is a name holding the same value, so the node's key
        # is what it was), then the node: each key is computed once
        for field, child in ast.iter_fields(node):
            if isinstance(child, ast.expr):
                setattr(node, field, self._rewrite(child))
            elif isinstance(child, list):
                setattr(node, field, [self._rewrite(c) if isinstance(c, ast.expr) else c for c in child])
        key = self._key(node)
        name = self._held(key) if key is not None else None
        return ast.Name(name, ast.Load()) if name is not None else node

    def line(self, code: str, nested: bool) -> str:
        """`code` (one generated line, `nested` inside an ``if``/``else``) rewritten to reuse the
        values names hold; the names and lists it writes are noted."""
        self._memo = {}
        stripped = code.strip()
        if not stripped or stripped.startswith("#") or stripped.endswith(":"):
            return code
        try:
            tree = ast.parse(stripped)
        except SyntaxError:  # not a whole statement (cannot happen in generated code): leave it
            return code
        stmt = tree.body[0] if len(tree.body) == 1 else None
        simple = (isinstance(stmt, ast.Assign) and len(stmt.targets) == 1
                  and isinstance(stmt.targets[0], ast.Name))
        if not simple or nested:
            self._forget(tree)
            return code
        target = stmt.targets[0].id
        changed = False
        if not isinstance(stmt.value, (ast.Name, ast.Constant)):
            before = ast.dump(stmt.value)
            stmt.value = self._rewrite(stmt.value)
            changed = ast.dump(stmt.value) != before
        key = self._key(stmt.value)
        self.assigned.add(target)
        self.value[target] = self._new() if key is None else key
        if key is not None and not isinstance(stmt.value, (ast.Name, ast.Constant)):
            # a copy or a constant is never replaced by a name, so it holds nothing to reuse
            self.holder.setdefault(key, []).append(target)
        if not changed:
            return code
        indent = code[:len(code) - len(code.lstrip())]
        return f"{indent}{target} = {ast.unparse(stmt.value)}"

    def _forget(self, tree: ast.AST) -> None:
        """A line not rewritten: the names it assigns hold new values, the lists it stores into
        new contents."""
        for node in ast.walk(tree):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                self.assigned.add(node.id)
                self.value[node.id] = self._new()
            elif isinstance(node, ast.Subscript) and isinstance(node.ctx, ast.Store):
                if isinstance(node.value, ast.Name):
                    self.epoch[node.value.id] = self.epoch.get(node.value.id, 0) + 1
