"""Elaborating a batch: each structure once, then only what an instance's overrides change.

`elaborate_batch(d, instances)` equals ``[elaborate(d, ov) for ov in instances]`` block by
block. The first instance with a given set of override names is elaborated in full, and the
elaborator records what every block's parameters read: the values of its level's params
(`Scope.reads`) and the overrides that name it. Another instance with the same names builds
its scopes (a subsystem's is shared when the parent values it reads are the same); in a scope
made afresh it evaluates only the params that refer, directly or through other params and
levels, to a value it changes (what each param refers to is read once from the sources), and
takes the others, and the block expressions over them, from the base. It then checks only the
blocks that read a changed name, shares those whose reads have the same values (same type,
dtype, shape and bits) and makes the others again; the wiring, record and aliases are shared.
A block made again with other ports than before (a port count from a param) sends the
instance to a full elaboration. For a 10,000-draw Monte Carlo of quad_fl_sensors (mass and
four sensor seeds) that remakes 13 of its 153 blocks an instance: about 1.1 ms of compile
for an instance instead of 15.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..base import expr as _expr
from ..base import limits
from ..base.errors import DiagramError
from ..format.diagram import BlockSpec, Diagram
from ..model.params import PLAIN_NUMBER, Scope, Unreadable
from .elaborate import Elaborated, FlatBlock, _Elaborator, _elaborate, _top_scope

__all__ = ["elaborate_batch"]


def elaborate_batch(d: Diagram, instances: Sequence[dict[str, Any]]) -> list[Elaborated]:
    """`elaborate(d, ov)` for every `ov` of `instances`, equal to it block by block, at a
    fraction of the cost: an instance is elaborated in full only when it is the first with its
    set of override names; the others share its wiring and re-validate only the blocks whose
    result can differ (an override that names the block has another value, or a param of its
    level that its parameters read has). Identical overrides share one `Elaborated`."""
    done: dict[tuple, Elaborated] = {}
    bases: dict[tuple, tuple[Elaborated, _Basis]] = {}
    out: list[Elaborated] = []
    for ov in instances:
        key = tuple(sorted((k, _key_text(v)) for k, v in ov.items()))
        el = done.get(key)
        if el is None:
            names = tuple(sorted(ov))
            with limits.metering():
                base = bases.get(names)
                el = _reelaborate(d, *base, dict(ov)) if base is not None else None
                if el is None:
                    el, made = _elaborate(d, dict(ov))
                    bases.setdefault(names, (el, _Basis.of(made)))
            done[key] = el
        out.append(el)
    return out


def _key_text(value: Any) -> str:
    """A text that tells override values apart (an array's repr elides its middle: not its bytes)."""
    if isinstance(value, np.ndarray):
        return f"ndarray{value.dtype.str}{value.shape}{value.tobytes().hex()}"
    return f"{type(value).__name__}:{value!r}"


_NONE = Unreadable()  # what a scope has for a name it has not evaluated


def _same(a: Any, b: Any) -> bool:
    """True if params values `a` and `b` are the same value: type, dtype, shape and every bit."""
    if type(a) is not type(b) or isinstance(a, Unreadable):
        return False
    if a is b:
        return True
    if isinstance(a, float):  # (np.float64 too) equal, and the same zero
        fa, fb = float(a), float(b)
        return fa == fb and (fa != 0.0 or math.copysign(1.0, fa) == math.copysign(1.0, fb))
    if isinstance(a, (np.ndarray, np.generic)):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    try:
        return bool(a == b)
    except (TypeError, ValueError):
        return False


def _changed(scope: Scope, read: dict[str, Any]) -> bool:
    """True unless every name in `read` has the same value in `scope` (a name that fails to
    evaluate counts as changed: making the block again reports it where elaboration would)."""
    for name, value in read.items():
        try:
            if not _same(scope.get(name), value):
                return True
        except (KeyError, DiagramError):
            return True
    return False


def _same_source(a: Any, b: Any) -> bool:
    """True if two params sources (as written: numbers, expression texts, lists of them, or
    evaluated values given as overrides) are the same."""
    if type(a) is not type(b):
        return False
    if isinstance(a, str):
        return a == b
    if isinstance(a, list):
        return len(a) == len(b) and all(_same_source(x, y) for x, y in zip(a, b))
    return _same(a, b)


def _source(scope: Scope, name: str) -> tuple[Any, bool]:
    """`name`'s source in `scope` and whether it is evaluated in the outer scope (an override
    of a subsystem param) rather than in `scope` itself."""
    if name in scope.overrides:
        return scope.overrides[name], scope.override_scope is not None
    return scope.raw[name], False


@dataclass
class _Dependencies:
    """What the params of one level refer to, read from their sources in the base instance."""

    users: dict[str, set[str]]        # name -> the params of the level whose source refers to it
    outer: dict[str, frozenset]       # param -> the outer level's names its override refers to
    opaque: set[str]                  # params whose source does not parse (evaluated every time)

    @classmethod
    def of(cls, scope: Scope, names_of: dict[str, frozenset | None]) -> "_Dependencies":
        users: dict[str, set[str]] = {}
        outer: dict[str, frozenset] = {}
        opaque: set[str] = set()
        for name in scope.raw:
            source, outside = _source(scope, name)
            names = _referred(source, names_of)
            if names is None:
                opaque.add(name)
            elif outside:
                outer[name] = names
            else:
                for used in names:
                    users.setdefault(used, set()).add(name)
        return cls(users, outer, opaque)

    def changed(self, new: Scope, old: Scope, outer_changed: set[str]) -> set[str]:
        """The params of `new` that may have other values than in `old` (the same level in the
        base instance): those given another source (only overrides differ), those whose override
        refers to a name in `outer_changed`, those that do not parse, and every param that
        refers to one of these."""
        start = set(self.opaque)
        for name in new.overrides.keys() | old.overrides.keys():
            (source, outside), (source_old, outside_old) = _source(new, name), _source(old, name)
            if outside != outside_old or not _same_source(source, source_old):
                start.add(name)
        start.update(name for name, names in self.outer.items() if not names.isdisjoint(outer_changed))
        changed: set[str] = set()
        while start:
            name = start.pop()
            if name not in changed:
                changed.add(name)
                start.update(self.users.get(name, ()))
        return changed


def _referred(source: Any, names_of: dict[str, frozenset | None]) -> frozenset | None:
    """The names a params source refers to (None: an expression that does not parse)."""
    if isinstance(source, list):
        parts = [_referred(v, names_of) for v in source]
        return None if any(p is None for p in parts) else frozenset().union(*parts)
    if not isinstance(source, str):
        return frozenset()
    if source not in names_of:  # a plain number refers to nothing (a drawn value: no parse)
        try:
            names_of[source] = (frozenset() if PLAIN_NUMBER.fullmatch(source.strip())
                                else _expr.parse(source).names)
        except (_expr.ExprError, limits.LimitExceeded):
            names_of[source] = None
    return names_of[source]


@dataclass
class _Basis:
    """How the full elaboration of one instance went, for the instances that reuse it."""

    levels: list[str]                          # per block: the prefix of its level ('' at the top)
    reads: list[dict[str, Any]]                # per block: the values of its level's params it read
    subsystems: list[tuple[str, str, BlockSpec, Scope]]  # (prefix, parent prefix, spec, scope), parents first
    overrides: dict[str, Any]                  # the dotted overrides it was made with
    outside: dict[str, dict[str, Any] | None] = field(default_factory=dict)  # `outside_reads`, kept
    names_of: dict[str, frozenset | None] = field(default_factory=dict)      # text -> `_referred`
    dependencies: dict[str, _Dependencies] = field(default_factory=dict)      # level prefix -> of its scope
    readers: dict[str, dict[str, list[int]]] = field(default_factory=dict)  # prefix -> name -> blocks
    unreadable: list[int] = field(default_factory=list)   # blocks that read a name that failed
    index: dict[str, int] = field(default_factory=dict)   # block path -> its index

    @classmethod
    def of(cls, el: _Elaborator) -> "_Basis":
        basis = cls([lvl.prefix for _, lvl, _ in el.pending], el.reads, el.subsystems, dict(el.overrides))
        for i, (fb, prefix, read) in enumerate(zip(el.blocks, basis.levels, basis.reads)):
            basis.index[fb.path] = i
            for name, value in read.items():
                basis.readers.setdefault(prefix, {}).setdefault(name, []).append(i)
                if isinstance(value, Unreadable):
                    basis.unreadable.append(i)
        return basis

    def changed(self, prefix: str, new: Scope, old: Scope, outer_changed: set[str]) -> set[str]:
        """The params of level `prefix` that may differ in `new` from `old`, the base's scope."""
        if prefix not in self.dependencies:
            self.dependencies[prefix] = _Dependencies.of(old, self.names_of)
        return self.dependencies[prefix].changed(new, old, outer_changed)

    def suspects(self, changed: dict[str, set[str]], paths: list[str]) -> list[int]:
        """The blocks that may differ, in order: those that read a name in `changed` (per level
        prefix) or one that failed to evaluate, and those at `paths` (overrides name them)."""
        out = set(self.unreadable)
        for prefix, names in changed.items():
            readers = self.readers.get(prefix, {})
            for name in names:
                out.update(readers.get(name, ()))
        out.update(self.index[path] for path in paths if path in self.index)
        return sorted(out)

    def outside_reads(self, prefix: str, scope: Scope, parent: Scope) -> dict[str, Any] | None:
        """The values of the `parent` params that the subsystem scope `scope` (at `prefix`)
        depends on: every one of its params evaluated afresh, the parent's reads recorded. None
        when one of its params fails to evaluate (the scope is then never shared)."""
        if prefix not in self.outside:
            outer, parent.reads = parent.reads, set()
            try:
                scope.fresh().evaluate_all()
                self.outside[prefix] = parent.values_of(parent.reads)
            except (DiagramError, limits.LimitExceeded):
                self.outside[prefix] = None
            finally:
                parent.reads = outer
        return self.outside[prefix]


def _reelaborate(d: Diagram, base: Elaborated, basis: _Basis, overrides: dict[str, Any]) -> Elaborated | None:
    """`elaborate(d, overrides)` from `base`, an elaboration of `d` with overrides of the same
    names: blocks whose params cannot differ are shared, the others made again. None when a
    block made again has other ports than in `base` (the wiring would differ)."""
    scope = _top_scope(d, overrides)
    maybe = basis.changed("", scope, base.scope, set())
    scope.take_values(base.scope, maybe)
    values = scope.evaluate_all()
    changed = {"": {name for name in maybe if not _same(values[name], base.scope.values.get(name, _NONE))}}
    dotted = {k: v for k, v in overrides.items() if "." in k}
    el = _Elaborator(dotted)
    direct: dict[str, list[str]] = {}
    for key in dotted:
        direct.setdefault(key.rpartition(".")[0], []).append(key)
    scopes = {"": scope}
    base_scopes = {"": base.scope, **{prefix: sc for prefix, _, _, sc in basis.subsystems}}
    for prefix, parent, spec, shared in basis.subsystems:
        # a subsystem whose params get the same values as in `base` shares its evaluated scope
        outside = basis.outside_reads(prefix, shared, base_scopes[parent])
        if (outside is not None and all(_same(dotted[k], basis.overrides[k]) for k in direct.get(prefix[:-1], ()))
                and not _changed(scopes[parent], outside)):
            scopes[prefix], changed[prefix] = shared, set()
        else:
            scopes[prefix] = el.sub_scope(scopes[parent], spec, prefix[:-1])
            changed[prefix] = basis.changed(prefix, scopes[prefix], shared, changed[parent])
            scopes[prefix].take_values(shared, changed[prefix])
    blocks = list(base.blocks)     # the others read only names whose values are the base's
    for i in basis.suspects(changed, [path for path, keys in direct.items()
                                      if any(not _same(dotted[k], basis.overrides[k]) for k in keys)]):
        fb, level, keys = base.blocks[i], scopes[basis.levels[i]], direct.get(base.blocks[i].path, ())
        if any(not _same(dotted[k], basis.overrides[k]) for k in keys) or _changed(level, basis.reads[i]):
            block, model = el.make_block(fb.spec, fb.path, level)
            if (block.input_ports() != fb.block.input_ports()
                    or block.output_ports() != fb.block.output_ports()):
                return None
            blocks[i] = FlatBlock(fb.path, fb.spec, block, model, fb.inputs, fb.input_locs, fb.top_port)
    return Elaborated(blocks, base.record, values, scope, base.aliases)
