"""Which top-level params an exported FMU can take at run time, and what it computes from them.

The code generator binds every parameter into the step code as a literal. A top-level param
that is a number can still be an FMU parameter, set before initialisation, when the FMU can
compute every bound value it changes. That is decided by compiling the diagram again with
the param set to two other values (as ``--set`` would) and comparing the bound params, the
initial states and the generated C cell by cell: each value it changes must be the value of
the diagram's own expression for that cell (engine/app/fmi/symbolic.py: ``gain: k1_z``,
``gain: Iz - Iy``, ``initial: (1 - rotors_at_rest) * omega_hover``), checked by evaluating it,
in a block that checks the value only by rules the FMU checks too (its declared `Bounds`) and
does not precompute from it (its own ``bind``, model validators or hand-written emitters:
fixed, unless it declares the param in ``runtime_params``). The cells are then read from the
FMU's array P at run time (`ccode.generate_c`'s ``param_refs``): P holds the settable params,
then the values computed from them (``derive``: C that runs whenever a param is set).

A top-level param defined by an expression of others (``omega_hover: sqrt(m * g / (4 * k))``)
is a *calculated* parameter: the FMU computes it (FMI's ``calculatedParameter``). Every other
param (one that changes a sample time or the structure, or that a block precomputes from)
stays fixed at its exported value, with the reason.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ...base.errors import DiagramError
from ...model.block import Block
from ...model.constraints import Bounds
from ...plan.tracegen import literal
from . import symbolic

#: validators that check a shape or a type only, never a value the FMU could be given
_HARMLESS = {"_scalar_or_vector", "_reject_bool", "_finite_times", "_evaluate"}


@dataclass
class Rule:
    """What a value must be: > lower (or >=), < upper (or <=), whole, finite; `where` names it."""

    lower: float = -np.inf
    lower_strict: bool = False
    upper: float = np.inf
    upper_strict: bool = False
    whole: bool = False
    finite: bool = False
    where: str = ""

    def add(self, b: Bounds, where: str, sign: float = 1.0) -> None:
        """Add `b`'s rules of a value v applied to sign * v (sign -1: a negated param)."""
        lo, hi = (b.lower(), b.gt is not None), (b.upper(), b.lt is not None)
        if sign < 0:
            lo, hi = ((-hi[0] if hi[0] is not None else None), hi[1]), ((-lo[0] if lo[0] is not None else None), lo[1])
        if lo[0] is not None and (lo[0] > self.lower or lo[0] == self.lower and lo[1]):
            self.lower, self.lower_strict, self.where = lo[0], lo[1], where
        if hi[0] is not None and (hi[0] < self.upper or hi[0] == self.upper and hi[1]):
            self.upper, self.upper_strict, self.where = hi[0], hi[1], where
        if b.whole or b.finite:
            self.whole, self.finite = self.whole or b.whole, True
            self.where = self.where or where


@dataclass
class Tunable:
    name: str
    slot: int                       # its index in P
    rule: Rule = field(default_factory=Rule)


@dataclass
class Parameters:
    tunable: dict = field(default_factory=dict)      # name -> Tunable
    calculated: dict = field(default_factory=dict)   # name -> its slot in P (computed by `derive`)
    formulas: dict = field(default_factory=dict)     # calculated name -> its expression as written
    fixed: dict = field(default_factory=dict)        # name -> why it is fixed
    refs: dict = field(default_factory=dict)         # node index -> field -> {cell: "P[j]"}
    x0: list = field(default_factory=list)           # (x index, slot in P)
    derive: list = field(default_factory=list)       # Python lines ``P[j] = ...`` (ccode translates them)
    checks: list = field(default_factory=list)       # (slot, Rule) of computed values a block checks
    n_slots: int = 0


def _validators_ok(cls: type, name: str) -> tuple[str, list[Bounds]]:
    """("" or why not, its Bounds): whether block class `cls` checks its param `name` only by
    declared `Bounds` (which the FMU checks too) and computes nothing from it."""
    declared = name in cls.runtime_params
    decorators = cls.Params.__pydantic_decorators__
    if not declared and cls.bind is not Block.bind:
        return "its own bind may check or precompute from it", []
    if not declared and decorators.model_validators:
        return "a validator checks or computes it with its other params", []
    if any(name in v.info.fields for v in decorators.field_validators.values()):
        return "a validator checks it", []
    if not declared and any(hasattr(cls, m) for m in ("emit_output", "emit_derivative", "emit_update",
                                                      "emit_project")):
        return "its hand-written code generator precomputes from it", []
    if name not in cls.Params.model_fields:
        return "it is computed by the block", []
    rules = []
    for meta in cls.Params.model_fields[name].metadata:
        if isinstance(meta, Bounds):
            if meta.or_value is not None:
                return "it allows one value outside its range", []
            rules.append(meta)
        elif getattr(meta, "func", None) is not None and meta.func.__qualname__ not in _HARMLESS:
            return "a validator checks it", []
    return "", rules


def _changed(a: Any, b: Any) -> np.ndarray | None:
    """Flat indices where bound values a and b differ; None if they cannot be compared cell by cell."""
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        if a.shape != b.shape or a.dtype.kind not in "fibu" or b.dtype.kind not in "fibu":
            return None if not np.array_equal(a, b) else np.array([], dtype=int)
        return np.flatnonzero(a.reshape(-1) != b.reshape(-1))
    try:
        same = bool(a == b)
    except (TypeError, ValueError):
        same = False
    return np.array([], dtype=int) if same else None


def _structure(plan: Any) -> tuple:
    return (plan.dt, plan.n_steps, plan.nx, tuple((nd.path, nd.type, nd.period, nd.x_shape, nd.xd_shape)
                                                  for nd in plan.nodes),
            tuple((s.dtype, s.shape) for s in plan.signals), plan.record,
            tuple((k, h.shape, h.dtype, np.asarray(h.default).tobytes()) for k, h in plan.inports.items()))


def _flat(value: Any) -> np.ndarray:
    return np.asarray(value, dtype=np.float64).reshape(-1)


@dataclass
class _Use:
    """The cells of one bound param (or initial state) that a top-level param changes."""

    key: tuple                      # (node index, field) or ("x0", index)
    cells: dict                     # flat cell -> symbolic node
    values: list                    # the flat bound values in each variant
    rules: list                     # Bounds the block checks them by
    where: str


def _spread_equal(runtime: np.ndarray, bound: np.ndarray) -> bool:
    """Whether the runtime param's cells, spread to the bound value's shape, are that value
    (False when they cannot be spread to it: e.g. 4 cells for a value of 1)."""
    try:
        return bool(np.array_equal(np.broadcast_to(runtime, bound.shape), bound))
    except ValueError:
        return False


def _uses(plan: Any, variants: list, sym: symbolic.Symbolic, name: str) -> tuple[str, list[_Use]]:
    """(why `name` cannot be set at run time or "", the values it changes)."""
    base = _structure(plan)
    if any(_structure(v) != base for v in variants[1:]):
        return "it changes the step, a sample time, a shape or an input's default", []
    uses: list[_Use] = []
    for nodes in zip(*(v.nodes for v in variants)):
        nd = nodes[0]
        spec = sym.blocks.get(nd.path, {})
        for fname, value in vars(nd.p).items():
            diffs = [_changed(value, vars(other.p).get(fname)) for other in nodes[1:]]
            if any(d is None for d in diffs):
                return f"it changes the param {fname} of block {nd.path} other than by value", []
            if not (isinstance(value, np.ndarray) and value.dtype.kind in "fibu"
                    or isinstance(value, (int, float, np.number, np.bool_))):
                continue  # not a number (a mode, a script): the same in every variant
            values = [_flat(vars(o.p)[fname]) for o in nodes]
            source = fname if fname in spec else next(
                (f for f in type(nd.block).runtime_params if f in spec and f in vars(nd.p)
                 and all(_spread_equal(_flat(vars(o.p)[f]), v) for o, v in zip(nodes, values))), None)
            exprs = sym.cells(nd.path, source, np.shape(value)[1:] if np.ndim(value) else ()) if source else None
            if exprs is not None and exprs.size != values[0].size:
                exprs = None
            # the cells it changes, and those whose formula reads it (a < b may not change)
            cells = set(np.union1d(*diffs).tolist() if len(diffs) > 1 else diffs[0].tolist())
            if exprs is not None:
                reading = {c for c, e in enumerate(exprs.reshape(-1)) if name in sym.reads(e)}
                if reading - cells and (nd.x_shape is not None or nd.xd_shape is not None):
                    return f"block {nd.path}'s {fname} reads it where the probes do not show, and may set its state", []
                cells |= reading
            if not cells:
                continue
            why, rules = _validators_ok(type(nd.block), source or fname)
            if why:
                return f"it sets {fname} of block {nd.path} ({nd.type}), and {why}", []
            rules = rules + list(nd.block.runtime_bounds(source or fname))
            if exprs is None:
                return f"block {nd.path} computes its {fname} from it", []
            flat = exprs.reshape(-1)
            op = next((o for o in (symbolic.inexact(flat[c]) for c in cells) if o), "")
            if op:
                return (f"block {nd.path}'s {fname} is computed from it with np.{op}, which numpy may compute "
                        "by its own SIMD code an ulp away from the C library's (the FMU's)"), []
            uses.append(_Use((nd.index, fname), {c: flat[c] for c in sorted(cells)}, values, rules,
                             f"{nd.path}.{source}"))
    x0s = [v.x0.reshape(-1) for v in variants]
    changed = np.flatnonzero(np.any([x != x0s[0] for x in x0s[1:]], axis=0))
    if len(changed):
        found = {}
        for i in changed.tolist():
            found[i] = next((u.cells[c] for u in uses for c in u.cells
                             if all(v[c] == x[i] for v, x in zip(u.values, x0s))), None)
            if found[i] is None:
                return "an initial state is computed from it", []
        uses.append(_Use(("x0", 0), found, x0s, [], "the initial state"))
    for a, b in zip(plan.xd0, variants[1].xd0):
        if (a is None) != (b is None) or a is not None and not np.array_equal(a, b):
            return "a discrete initial state depends on it", []
    return "", uses


def _variants(plan: Any, name: str, recompile: Callable[[str, float], Any]) -> list:
    """The plan recompiled with `name` set to two other values: well apart, else whole numbers
    (a seed), else near its value (asin(a) needs |a| <= 1); the last refusal is raised."""
    v0 = float(plan.params[0][name])
    near = [v0 * (1 + 2.0 ** -6), v0 * (1 + 2.0 ** -5)] if v0 else [2.0 ** -6, 2.0 ** -5]
    for thetas in ([v0 * 1.25 + 0.375, v0 * 1.5 + 0.75], [v0 + 1.0, v0 + 2.0], near):
        try:
            return [plan] + [recompile(name, th) for th in thetas]
        except DiagramError as exc:
            refused = exc
    raise refused


def find(plan: Any, d: Any, sets: dict, recompile: Callable[[str, float], Any],
         generate: Callable[[Any, dict], str]) -> Parameters:
    """The settable, calculated and fixed top-level params of `plan` (diagram `d` compiled with
    `sets`). `recompile(name, value)` compiles the diagram with the param set (raising
    `DiagramError` if refused); `generate(plan, refs)` gives the C source with those param refs."""
    out = Parameters()
    raw = {**dict(d.params), **{k: v for k, v in sets.items() if "." not in k}}
    values = plan.params[0]
    scalars = [n for n, v in values.items() if np.ndim(v) == 0]
    for n in values:
        if n not in scalars:
            out.fixed[n] = "a list param"
    independent = [n for n in scalars if not symbolic.is_calculated(raw.get(n))]
    sym = symbolic.Symbolic(d, sets, frozenset(independent))
    found: dict[str, tuple[list, list]] = {}
    for name in independent:
        try:
            variants = _variants(plan, name, recompile)
        except DiagramError as exc:
            out.fixed[name] = f"other values are refused at compile ({exc.message})"
            continue
        why, uses = _uses(plan, variants, sym, name)
        if not why and uses:
            probe = _refs({u.key: {c: "P[0]" for c in u.cells} for u in uses if u.key[0] != "x0"})
            if generate(variants[1], probe) != generate(plan, probe):
                why = "it changes more of the generated code than the values it sets"
        if why:
            out.fixed[name] = why
            continue
        found[name] = (uses, variants)
    _check_values(found, independent, values, out)
    _assign(found, sym, [n for n in scalars if n not in independent], values, raw, out)
    return out


def _refs(cells_by_key: dict) -> dict:
    out: dict = {}
    for (index, fname), cells in cells_by_key.items():
        out.setdefault(index, {})[fname] = cells
    return out


def _check_values(found: dict, independent: list, values: dict, out: Parameters) -> None:
    """Keep the params whose changed cells the expressions give exactly, in every variant."""
    for name, (uses, variants) in list(found.items()):
        names = {symbolic.symbol(n): f"P[{i}]" for i, n in enumerate(independent)}
        nodes = [node for u in uses for node in u.cells.values()]
        lines = symbolic.render(nodes, names, [f"P[{len(independent) + i}]" for i in range(len(nodes))])
        for k, variant in enumerate(variants):
            P = [float(variant.params[0][n]) for n in independent]
            got = symbolic.evaluate(lines, P + [0.0] * len(nodes))[len(P):]
            want = [float(u.values[k][c]) for u in uses for c in u.cells]
            if not np.array_equal(np.array(got), np.array(want), equal_nan=True):
                out.fixed[name] = "a block's value computed from it is not its expression's value in the FMU's arithmetic"
                del found[name]
                break


def _assign(found: dict, sym: symbolic.Symbolic, calculated: list, values: dict, raw: dict,
            out: Parameters) -> None:
    """Slots in P (settable params first, then computed values), refs, checks and `derive`."""
    for name in found:
        out.tunable[name] = Tunable(name, len(out.tunable))
    names = {symbolic.symbol(n): f"P[{t.slot}]" for n, t in out.tunable.items()}
    for n, v in values.items():
        if n not in out.tunable and np.ndim(v) == 0:
            names.setdefault(symbolic.symbol(n), literal(float(v)))
    slot_of: dict[str, int] = {}
    nodes, targets = [], []

    def slot(node: Any) -> int:
        if node.op == "ref" and node.value in names and node.value[2:] in out.tunable:
            return out.tunable[node.value[2:]].slot
        key = "\n".join(symbolic.render([node], names, ["_"]))
        if key not in slot_of:
            slot_of[key] = len(out.tunable) + len(slot_of)
            nodes.append(node)
            targets.append(f"P[{slot_of[key]}]")
        return slot_of[key]

    checked: dict[int, Rule] = {}
    for name, (uses, _) in found.items():
        for u in uses:
            for c, node in u.cells.items():
                j = slot(node)
                if u.key[0] == "x0":
                    out.x0.append((c, j))
                    continue
                out.refs.setdefault(u.key[0], {}).setdefault(u.key[1], {})[c] = f"P[{j}]"
                direct = node.op == "ref" and j < len(out.tunable)
                rule = out.tunable[node.value[2:]].rule if direct else checked.setdefault(j, Rule())
                for b in u.rules:
                    rule.add(b, u.where)
    out.x0 = sorted(set(out.x0))
    for n in calculated:
        top = sym.top.get(n)
        cells = symbolic.cells(top, ())
        if cells is None:
            out.fixed[n] = "it is computed from other params in a way the FMU cannot follow"
            continue
        out.calculated[n] = slot(cells[()])
        out.formulas[n] = str(raw[n])
    out.checks = sorted((j, r) for j, r in checked.items() if r != Rule())
    out.derive = symbolic.render(nodes, names, targets)
    out.n_slots = len(out.tunable) + len(slot_of)
