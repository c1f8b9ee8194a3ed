"""Which top-level params an exported FMU can take at run time, found by recompiling.

The code generator binds every parameter into the step code as a literal. A top-level param
can still be an FMU parameter that the importer sets before initialisation when the FMU can
compute everything it changes: here, when every bound value it changes is the param itself
or its negation (``gain: k1_z``, ``gain: -c``, ``initial: z0``), in a block whose params are
checked only by rules the FMU can check too (a value > 0, >= 0, finite). That is decided
by compiling the diagram again with the param set to two other values (as ``--set`` would)
and comparing the bound params, initial states and generated C cell by cell; the cells it
drives are then read from the FMU's parameter array P at run time (`ccode.generate_c`'s
``param_refs``), and the generated C of a recompiled variant must be the same text. Every
other param (one that enters a derived param like ``omega_hover: sqrt(m * g / (4 * k))``, a
block's own precomputation, a sample time, the structure) stays fixed at its exported value.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ...base.errors import DiagramError
from ...model.block import Block
from ...model.constraints import Bounds

#: AfterValidator functions of block params whose rule the FMU checks: qualname -> (bound, strict)
_RULES = {"_positive.<locals>.check": (0.0, True), "_non_negative.<locals>.check": (0.0, False),
          "_non_negative": (0.0, False)}


def _bounds_rules(b: Bounds) -> list[tuple[float, bool, int]] | None:
    """A declared `Bounds` as rules ``value * side > bound`` (or >=) the FMU checks, None when it
    says more than a range (a whole number, a value allowed outside the range)."""
    if b.whole or b.or_value is not None:
        return None
    rules = [(v, strict, 1) for v, strict in ((b.gt, True), (b.ge, False)) if v is not None]
    return rules + [(-v, strict, -1) for v, strict in ((b.lt, True), (b.le, False)) if v is not None]
#: validators that check a shape or a type only, never a value the FMU could be given
_HARMLESS = {"_scalar_or_vector", "_reject_bool", "_finite_times", "_evaluate"}


@dataclass
class Tunable:
    name: str
    slot: int                       # its index in P
    lower: float = -np.inf          # the value must be > lower (strict) or >= lower
    lower_strict: bool = False
    upper: float = np.inf
    upper_strict: bool = False
    rule: str = ""                  # where the bounds come from, for the refusal message


@dataclass
class Parameters:
    tunable: dict = field(default_factory=dict)      # name -> Tunable
    fixed: dict = field(default_factory=dict)        # name -> why it is fixed
    refs: dict = field(default_factory=dict)         # node index -> field -> {cell: "P[j]" or "(-P[j])"}
    x0: list = field(default_factory=list)           # (x index, slot, sign)


def _validators_ok(cls: type, name: str) -> tuple[bool, list[tuple[float, bool, int]]]:
    """Whether block class `cls` checks its param `name` only by rules the FMU can check, and those
    rules: (bound, strict, side) for ``value * side > bound`` (>= when not strict)."""
    if cls.bind is not Block.bind or cls.Params.__pydantic_decorators__.model_validators:
        return False, []
    if any(name in v.info.fields for v in cls.Params.__pydantic_decorators__.field_validators.values()):
        return False, []
    if any(hasattr(cls, m) for m in ("emit_output", "emit_derivative", "emit_update", "emit_project")):
        return False, []
    rules = []
    for meta in cls.Params.model_fields[name].metadata:
        if isinstance(meta, Bounds):
            declared = _bounds_rules(meta)
            if declared is None:
                return False, []
            rules += declared
            continue
        func = getattr(meta, "func", None)
        if func is None:
            continue
        qual = getattr(func, "__qualname__", "")
        if qual in _RULES:
            rules.append((*_RULES[qual], 1))
        elif qual not in _HARMLESS:
            return False, []
    return True, rules


def _changed(a: Any, b: Any) -> np.ndarray | None:
    """Flat indices where bound values a and b differ; None if they cannot be compared cell by cell."""
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        if a.shape != b.shape or a.dtype.kind not in "fib" or b.dtype.kind not in "fib":
            return None if not np.array_equal(a, b) else np.array([], dtype=int)
        return np.flatnonzero(a.reshape(-1) != b.reshape(-1))
    try:
        same = bool(a == b)
    except (TypeError, ValueError):
        same = False
    return np.array([], dtype=int) if same else None


def _signs(values: list[np.ndarray], cells: np.ndarray, thetas: list[float]) -> np.ndarray | None:
    """+1/-1 per cell when each cell is theta (or -theta) in every variant, else None."""
    signs = np.zeros(len(cells))
    for s in (1.0, -1.0):
        hit = np.all([v.reshape(-1)[cells] == s * th for v, th in zip(values, thetas)], axis=0)
        signs[(signs == 0) & hit] = s
    return signs if np.all(signs != 0) else None


def _structure(plan: Any) -> tuple:
    return (plan.dt, plan.n_steps, plan.nx, tuple((nd.path, nd.type, nd.period, nd.x_shape, nd.xd_shape)
                                                  for nd in plan.nodes),
            tuple((s.dtype, s.shape) for s in plan.signals), plan.record,
            tuple((k, h.shape, h.dtype, np.asarray(h.default).tobytes()) for k, h in plan.inports.items()))


def find(plan: Any, recompile: Callable[[str, float], Any], generate: Callable[[Any, dict], str]) -> Parameters:
    """The tunable and fixed top-level params of `plan`. `recompile(name, value)` compiles the
    diagram with the param set (raising `DiagramError` if refused); `generate(plan, refs)` gives
    the C source with those param refs."""
    out = Parameters()
    base = _structure(plan)
    found: dict = {}      # name -> (refs {(node, field): (cells, signs)}, x0 [(i, sign)], rules)
    for name, value in plan.params[0].items():
        if np.ndim(value) != 0:
            out.fixed[name] = "a list param"
            continue
        v0 = float(value)
        thetas = [v0, v0 * 1.25 + 0.375, v0 * 1.5 + 0.75]
        try:
            variants = [plan] + [recompile(name, th) for th in thetas[1:]]
        except DiagramError as exc:
            out.fixed[name] = f"other values are refused at compile ({exc.message})"
            continue
        why, refs, x0, rules = _compare(plan, variants, thetas, base)
        if why:
            out.fixed[name] = why
            continue
        if refs and generate(variants[1], _texts(refs, 0)) != generate(plan, _texts(refs, 0)):
            out.fixed[name] = "it changes more of the generated code than the values it sets"
            continue
        found[name] = (refs, x0, rules)
    # a value two params set (omega0: omega_hover sets omega0's cells from either) stays fixed
    claims: dict = {}
    for name, (refs, x0, _) in found.items():
        for (index, fname), (cells, _) in refs.items():
            for c in cells:
                claims.setdefault((index, fname, int(c)), []).append(name)
        for i, _ in x0:
            claims.setdefault(("x0", int(i)), []).append(name)
    shared = {n for names in claims.values() if len(names) > 1 for n in names}
    for name in shared:
        others = sorted({m for names in claims.values() if name in names for m in names} - {name})
        out.fixed[name] = f"{', '.join(others)} set{'s' if len(others) == 1 else ''} the same values"
    for name, (refs, x0, rules) in found.items():
        if name in shared:
            continue
        t = Tunable(name, len(out.tunable))
        for bound, strict, sign, where in rules:  # value * sign must be > (or >=) bound
            if sign > 0 and (bound > t.lower or bound == t.lower and strict):
                t.lower, t.lower_strict, t.rule = bound, strict, where
            elif sign < 0 and (-bound < t.upper or -bound == t.upper and strict):
                t.upper, t.upper_strict, t.rule = -bound, strict, where
        out.tunable[name] = t
        for index, fields in _texts(refs, t.slot).items():
            for fname, cells in fields.items():
                out.refs.setdefault(index, {}).setdefault(fname, {}).update(cells)
        out.x0 += [(int(i), t.slot, s) for i, s in x0]
    return out


def _texts(refs: dict, slot: int) -> dict:
    """node index -> field -> {cell: "P[slot]" or "(-P[slot])"}."""
    text = {1.0: f"P[{slot}]", -1.0: f"(-P[{slot}])"}
    out: dict = {}
    for (index, fname), (cells, signs) in refs.items():
        out.setdefault(index, {})[fname] = {int(c): text[s] for c, s in zip(cells, signs)}
    return out


def _compare(plan: Any, variants: list, thetas: list[float], base: tuple) -> tuple[str, dict, list, list]:
    """(why not tunable or "", {(node, field): (cells, signs)}, [(x index, sign)], [(bound, strict, sign, where)])."""
    if any(_structure(v) != base for v in variants[1:]):
        return "it changes the step, a sample time, a shape or an input's default", {}, [], []
    refs, rules = {}, []
    for nodes in zip(*(v.nodes for v in variants)):
        nd = nodes[0]
        for fname, value in vars(nd.p).items():
            diffs = [_changed(value, vars(other.p).get(fname)) for other in nodes[1:]]
            if any(d is None for d in diffs):
                return f"it changes the param {fname} of block {nd.path} other than by value", {}, [], []
            cells = np.union1d(*diffs) if len(diffs) > 1 else diffs[0]
            if not len(cells):
                continue
            signs = _signs([vars(o.p)[fname] for o in nodes], cells, thetas)
            if signs is None:
                return f"block {nd.path} computes its {fname} from it", {}, [], []
            ok, found = _validators_ok(type(nd.block), fname)
            if not ok:
                return f"block {nd.path} ({nd.type}) checks or precomputes its {fname} in ways the FMU cannot", {}, [], []
            for s in set(signs.tolist()):
                rules += [(b, strict, s * side, f"{nd.path}.{fname}") for b, strict, side in found]
            refs[(nd.index, fname)] = (cells, signs)
    x0s = [v.x0.reshape(-1) for v in variants]
    cells = np.flatnonzero(np.any([x != x0s[0] for x in x0s[1:]], axis=0))
    x0 = []
    if len(cells):
        signs = _signs(x0s, cells, thetas)
        if signs is None:
            return "an initial state is computed from it", {}, [], []
        x0 = list(zip(cells.tolist(), signs.tolist()))
    for a, b in zip(plan.xd0, variants[1].xd0):
        if (a is None) != (b is None) or a is not None and not np.array_equal(a, b):
            return "a discrete initial state depends on it", {}, [], []
    return "", refs, x0, rules
