"""Elaborating a batch: each structure once, then only what an instance's overrides change.

`elaborate_batch(d, instances)` equals ``[elaborate(d, ov) for ov in instances]`` block by
block. The first instance with a given set of override names is elaborated in full, and the
elaborator records what every block's parameters read: the values of its level's params
(`Scope.reads`) and the overrides that name it. Another instance with the same names builds
its scopes (a subsystem's is shared when the parent values it reads are the same), then
shares every block whose reads have the same values (same type, dtype, shape and bits) and
makes the others again; the wiring, record and aliases are shared. A block made again with
other ports than before (a port count from a param) sends the instance to a full
elaboration. For a 10,000-draw Monte Carlo of quad_fl_sensors (mass and four sensor seeds)
that remakes 13 of its 153 blocks an instance: about 2 ms instead of 15.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..base import limits
from ..base.errors import DiagramError
from ..format.diagram import BlockSpec, Diagram
from ..model.params import Scope, Unreadable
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


def _same(a: Any, b: Any) -> bool:
    """True if params values `a` and `b` are the same value: type, dtype, shape and every bit."""
    if type(a) is not type(b) or isinstance(a, Unreadable):
        return False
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


@dataclass
class _Basis:
    """How the full elaboration of one instance went, for the instances that reuse it."""

    levels: list[str]                          # per block: the prefix of its level ('' at the top)
    reads: list[dict[str, Any]]                # per block: the values of its level's params it read
    subsystems: list[tuple[str, str, BlockSpec, Scope]]  # (prefix, parent prefix, spec, scope), parents first
    overrides: dict[str, Any]                  # the dotted overrides it was made with
    outside: dict[str, dict[str, Any] | None] = field(default_factory=dict)  # `outside_reads`, kept

    @classmethod
    def of(cls, el: _Elaborator) -> "_Basis":
        return cls([lvl.prefix for _, lvl, _ in el.pending], el.reads, el.subsystems, dict(el.overrides))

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
    values = scope.evaluate_all()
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
            scopes[prefix] = shared
        else:
            scopes[prefix] = el.sub_scope(scopes[parent], spec, prefix[:-1])
    blocks: list[FlatBlock] = []
    for fb, prefix, read in zip(base.blocks, basis.levels, basis.reads):
        level = scopes[prefix]
        keys = direct.get(fb.path, ())
        if any(not _same(dotted[k], basis.overrides[k]) for k in keys) or _changed(level, read):
            block, model = el.make_block(fb.spec, fb.path, level)
            if (block.input_ports() != fb.block.input_ports()
                    or block.output_ports() != fb.block.output_ports()):
                return None
            fb = FlatBlock(fb.path, fb.spec, block, model, fb.inputs, fb.input_locs, fb.top_port)
        blocks.append(fb)
    return Elaborated(blocks, base.record, values, scope, base.aliases)
