"""Elaboration: evaluate params, validate block parameters, flatten subsystems.

The result is a flat list of `FlatBlock` (hierarchical names such as
``controller.altitude.thrust``) whose inputs point at `Endpoint` outputs of other
flat blocks, with subsystem `Inport`/`Outport` blocks resolved away.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any, Callable

import pydantic

from ..model.block import Block, Port
from ..format.diagram import BlockSpec, Diagram, Ref
from ..base import limits
from ..base.errors import DiagramError, Location, Origin, origin_label, origin_loc
from ..model.params import Scope
from ..format.yamlio import LocDict, LocList

Endpoint = tuple  # (flat block path, output port name)


@dataclass
class FlatBlock:
    path: str
    spec: BlockSpec
    block: Block
    model: pydantic.BaseModel
    inputs: list[Endpoint] = field(default_factory=list)   # one per input port, alias-resolved
    input_locs: list[Location] = field(default_factory=list)
    top_port: bool = False  # a top-level Inport/Outport (host I/O)


@dataclass
class Elaborated:
    blocks: list[FlatBlock]
    record: list[tuple[str, Endpoint, Location]]
    params: dict[str, Any]          # evaluated top-level params
    scope: Scope
    aliases: dict[str, Endpoint] = field(default_factory=dict)  # 'sub.out' -> the real endpoint


def _pydantic_message(err: dict) -> str:
    msg = err.get("msg", "invalid value")
    for prefix in ("Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix):]
    return msg


def _value_loc(spec: BlockSpec, loc_path: tuple) -> Location:
    node: Any = spec.data
    loc = spec.loc
    for part in loc_path:
        if isinstance(node, LocDict) and part in node:
            loc = node.loc_of(part)
            node = node[part]
        elif isinstance(node, LocList) and isinstance(part, int) and 0 <= part < len(node):
            loc = node.loc_of(part)
            node = node[part]
        else:
            break
    return loc


def _value_origin(name: str, value: Any) -> Location:
    """Where an override's value was written: the value's own place (a sweep-file cell), else
    its name's (the header cell, or the command line)."""
    return origin_loc(value) if isinstance(value, Origin) else origin_loc(name)


class _Elaborator:
    def __init__(self, overrides: dict[str, Any]) -> None:
        self.overrides = dict(overrides)
        self.used: set[str] = set()
        self.blocks: list[FlatBlock] = []
        self.by_path: dict[str, FlatBlock] = {}
        # alias endpoints (subsystem ports, inner Inports) -> (level, Ref) still to resolve
        self.aliases: dict[Endpoint, tuple["_Level", Ref]] = {}
        self.pending: list[tuple[FlatBlock, "_Level", list[Ref]]] = []
        self.subsystems: list[tuple[str, str, BlockSpec, Scope]] = []  # (prefix, parent's prefix, spec, scope)
        self.reads: list[dict[str, Any]] = []  # per block made: the scope values its params read

    # -- levels ---------------------------------------------------------------------------------

    def level(self, d: Diagram, prefix: str, scope: Scope, parent: "_Level | None") -> "_Level":
        lvl = _Level(d, prefix, scope, parent, self.by_path)
        for name, spec in d.blocks.items():
            path = prefix + name
            if spec.type == "Subsystem":
                self.subsystem(lvl, spec, path)
                continue
            if spec.cls.type_name in ("Inport", "Outport") and parent is not None:
                continue  # interface of this subsystem: resolved through aliases
            block, model = self.make_block(spec, path, scope)
            fb = FlatBlock(path, spec, block, model, top_port=spec.cls.structural)
            self.blocks.append(fb)
            self.by_path[path] = fb
            self.pending.append((fb, lvl, self.input_refs(spec, block.input_ports(), path)))
        return lvl

    def input_refs(self, spec: BlockSpec, ports: tuple[Port, ...], path: str) -> list[Ref]:
        names = [p.name for p in ports]
        if not ports:
            if spec.inputs:
                raise DiagramError(f"a {spec.type} block has no inputs, but 'inputs' is given",
                                   spec.inputs_loc, path=path, hint="remove 'inputs'")
            return []
        if spec.inputs is None:
            raise DiagramError(f"input '{names[0]}' is not connected", spec.loc, path=path,
                               hint=f"add 'inputs: [{', '.join('<signal>' for _ in names)}]' "
                                    f"(ports: {', '.join(names)})")
        if isinstance(spec.inputs, list):
            if len(spec.inputs) > len(ports):
                raise DiagramError(f"{len(spec.inputs)} inputs given, but a {spec.type} block here has "
                                   f"{len(ports)} ({', '.join(names)})", spec.inputs_loc, path=path,
                                   hint="remove the extra inputs, or check the block's parameters "
                                        "(e.g. Sum's signs) that set the number of ports")
            if len(spec.inputs) < len(ports):
                missing = names[len(spec.inputs)]
                raise DiagramError(f"input '{missing}' is not connected ({len(spec.inputs)} of "
                                   f"{len(ports)} inputs given: {', '.join(names)})", spec.inputs_loc,
                                   path=path, hint="connect every input port")
            return list(spec.inputs)
        for port in spec.inputs:
            if port not in names:
                near = difflib.get_close_matches(port, names, n=1)
                raise DiagramError(f"unknown input port '{port}' on a {spec.type} block",
                                   spec.inputs[port].loc, path=path,
                                   hint=f"did you mean '{near[0]}'?" if near else f"ports: {', '.join(names)}")
        for port in names:
            if port not in spec.inputs:
                raise DiagramError(f"input '{port}' is not connected", spec.inputs_loc, path=path,
                                   hint=f"add '{port}: <signal>' to 'inputs'")
        return [spec.inputs[n] for n in names]

    def make_block(self, spec: BlockSpec, path: str, scope: Scope) -> tuple[Block, Any]:
        raw = dict(spec.params)
        override_locs: dict[str, Location] = {}
        for key in list(self.overrides):
            head, _, pname = key.rpartition(".")
            if head == path:
                if pname not in spec.cls.Params.model_fields:
                    fields = list(spec.cls.Params.model_fields)
                    near = difflib.get_close_matches(pname, fields, n=1)
                    raise DiagramError(f"{origin_label(key)}: a {spec.type} block has no parameter '{pname}'",
                                       origin_loc(key),
                                       hint=f"did you mean '{head}.{near[0]}'?" if near else
                                       f"parameters: {', '.join(fields) or 'none'}")
                raw[pname] = self.overrides[key]
                override_locs[pname] = _value_origin(key, self.overrides[key])
                self.used.add(key)
        outer, scope.reads = scope.reads, set()
        try:
            model = spec.cls.Params.model_validate(raw, context={"scope": scope})
        except pydantic.ValidationError as exc:
            err = exc.errors()[0]
            # keep field names and list indices; drop pydantic's union-branch labels
            loc_path = tuple(part for i, part in enumerate(err.get("loc", ()))
                             if isinstance(part, int) or (i == 0 and isinstance(part, str)))
            field_name = loc_path[0] if loc_path else ""
            loc = override_locs.get(field_name) or _value_loc(spec, loc_path)
            where = ".".join(str(p) for p in loc_path)
            what = f"parameter '{where}'" if where else "parameters"
            msg = _pydantic_message(err)
            if err.get("type") == "missing":
                msg = "is required"
                loc = spec.data.loc
            ctx = err.get("ctx") or {}
            cause = ctx.get("error")
            hint = (cause.hint if isinstance(cause, limits.LimitExceeded) else
                    ctx.get("hint") or _field_hint(spec.cls, field_name))
            raise DiagramError(f"{what} of {spec.type}: {msg}", loc, path=path, hint=hint) from None
        finally:
            read, scope.reads = scope.reads, outer
        self.reads.append(scope.values_of(read))
        try:
            block = spec.cls(model)
        except ValueError as exc:
            raise DiagramError(f"{spec.type}: {exc}", spec.loc, path=path) from None
        return block, model

    def subsystem(self, lvl: "_Level", spec: BlockSpec, path: str) -> None:
        sub = spec.sub
        assert sub is not None  # load() always attaches it
        scope = self.sub_scope(lvl.scope, spec, path)
        self.subsystems.append((path + ".", lvl.prefix, spec, scope))
        inner = self.level(sub, path + ".", scope, lvl)
        lvl.subs[spec.name] = inner
        inports = [n for n, s in sub.blocks.items() if s.type == "Inport"]
        ports = tuple(Port(n) for n in inports)
        refs = self.input_refs(spec, ports, path)
        for name, ref in zip(inports, refs):
            self.aliases[(path + "." + name, "out")] = (lvl, ref)
        for name, s in sub.blocks.items():
            if s.type == "Outport":
                orefs = self.input_refs(s, (Port("in"),), path + "." + name)
                self.aliases[(path, name)] = (inner, orefs[0])

    def sub_scope(self, outer: Scope, spec: BlockSpec, path: str) -> Scope:
        """The scope of the subsystem `spec` at `path`: its params, with the values the block
        (and the overrides that name `path`) give them evaluated in `outer`."""
        sub = spec.sub
        overrides_raw = dict(spec.params.get("params") or {})
        olocs = {}
        pmap = spec.params.get("params")
        if isinstance(pmap, LocDict):
            olocs = {k: pmap.loc_of(k) for k in pmap}
        for key in list(self.overrides):
            head, _, pname = key.rpartition(".")
            if head == path:
                overrides_raw[pname] = self.overrides[key]
                olocs[pname] = _value_origin(key, self.overrides[key])
                self.used.add(key)
        for name in overrides_raw:
            if name not in sub.params:
                near = difflib.get_close_matches(name, list(sub.params), n=1)
                raise DiagramError(f"subsystem '{path}' has no param '{name}'", olocs.get(name, spec.loc),
                                   path=path, hint=f"did you mean '{near[0]}'?" if near else
                                   f"its params: {', '.join(sub.params) or 'none'}")
        return Scope(sub.params, sub.file, {k: sub.params.loc_of(k) for k in sub.params},
                     overrides=overrides_raw, override_scope=outer, override_locs=olocs, folder=_folder(sub))

    # -- references -----------------------------------------------------------------------------

    def endpoint(self, lvl: "_Level", ref: Ref) -> Endpoint:
        """Resolve a reference written at `lvl` to a real block output (following aliases)."""
        ep = lvl.lookup(ref)
        seen = [ep]
        while ep in self.aliases:
            alvl, aref = self.aliases[ep]
            ep = alvl.lookup(aref)
            if ep in seen:
                chain = " -> ".join(f"{p}.{port}" for p, port in seen + [ep])
                raise DiagramError(f"subsystem ports are wired to themselves: {chain}", ref.loc,
                                   hint="a signal must come from a block output")
            seen.append(ep)
        return ep


def _alike(name: str, port: str) -> bool:
    return port == name or bool(difflib.get_close_matches(name, [port], n=1, cutoff=0.75))


class _Level:
    def __init__(self, d: Diagram, prefix: str, scope: Scope, parent: "_Level | None",
                 by_path: dict[str, FlatBlock]) -> None:
        self.by_path = by_path
        self.d = d
        self.prefix = prefix
        self.scope = scope
        self.parent = parent
        self.subs: dict[str, _Level] = {}

    def _port_hint(self, name: str) -> str:
        """For a reference `name` that is no block here: the outputs, or else the inputs (and the
        signals that feed them), at this level whose port is called like it."""
        outputs, inputs = [], []
        for bname, spec in self.d.blocks.items():
            fb = self.by_path.get(self.prefix + bname)
            if fb is None:
                continue
            ports = fb.block.output_ports()
            if len(ports) > 1:
                outputs += [f"{bname}.{p.name}" for p in ports if _alike(name, p.name)]
            refs = spec.inputs if isinstance(spec.inputs, list) else list((spec.inputs or {}).values())
            inputs += [(f"{bname}.{p.name}", r.text) for p, r in zip(fb.block.input_ports(), refs)
                       if _alike(name, p.name)]
        if outputs:
            return "did you mean " + " or ".join(f"'{o}'" for o in outputs[:3]) + "?"
        if inputs:
            port, feed = inputs[0]
            return (f"'{name}' is the input {port}, not a signal: refer to what feeds it, '{feed}'")
        return "a reference starts with the name of a block at the same level"

    def lookup(self, ref: Ref) -> Endpoint:
        parts = ref.text.split(".")
        return self._lookup(parts, ref)

    def _lookup(self, parts: list[str], ref: Ref) -> Endpoint:
        head = parts[0]
        spec = self.d.blocks.get(head)
        where = f" in subsystem '{self.prefix[:-1]}'" if self.prefix else ""
        if spec is None:
            near = difflib.get_close_matches(head, list(self.d.blocks), n=1)
            raise DiagramError(f"unknown block '{head}'{where} in reference '{ref.text}'", ref.loc,
                               hint=f"did you mean '{near[0]}'?" if near else self._port_hint(head))
        path = self.prefix + head
        if spec.type == "Subsystem":
            sub = self.subs[head]
            outports = [n for n, s in spec.sub.blocks.items() if s.type == "Outport"]
            if len(parts) == 1:
                if len(outports) == 1:
                    return (path, outports[0])
                raise DiagramError(f"subsystem '{head}' has {len(outports)} outputs"
                                   f"{' (' + ', '.join(outports) + ')' if outports else ''}; "
                                   f"say which, e.g. '{head}.{outports[0] if outports else 'out'}'",
                                   ref.loc)
            if len(parts) == 2 and parts[1] in outports:
                return (path, parts[1])
            if parts[1] not in spec.sub.blocks:
                near = difflib.get_close_matches(parts[1], outports + list(spec.sub.blocks), n=1)
                raise DiagramError(f"subsystem '{head}' has no output or block '{parts[1]}' "
                                   f"(reference '{ref.text}')", ref.loc,
                                   hint=f"did you mean '{near[0]}'?" if near else
                                   f"outputs: {', '.join(outports) or 'none'}")
            return sub._lookup(parts[1:], ref)
        if spec.type == "Outport":
            raise DiagramError(f"'{head}' is an Outport: it has no output to connect", ref.loc,
                               hint="connect the signal that feeds the Outport instead")
        fb = self.by_path.get(path)
        outs = [p.name for p in fb.block.output_ports()] if fb is not None else ["out"]
        if len(parts) == 1:
            if len(outs) == 1:
                return (path, outs[0])
            if not outs:
                raise DiagramError(f"block '{head}' ({spec.type}) has no outputs", ref.loc)
            raise DiagramError(f"block '{head}' has several outputs ({', '.join(outs)}); say which, "
                               f"e.g. '{head}.{outs[0]}'", ref.loc)
        if len(parts) > 2:
            raise DiagramError(f"'{head}' is a {spec.type} block, not a subsystem: "
                               f"'{ref.text}' has too many parts", ref.loc,
                               hint=f"write '{head}' or '{head}.<port>'")
        if parts[1] not in outs:
            near = difflib.get_close_matches(parts[1], outs, n=1)
            raise DiagramError(f"block '{head}' ({spec.type}) has no output '{parts[1]}'", ref.loc,
                               hint=f"did you mean '{head}.{near[0]}'?" if near else
                               f"outputs: {', '.join(outs) or 'none'}")
        return (path, parts[1])


def _folder(d: Diagram) -> str | None:
    """The folder of `d`'s file (None for a diagram without one: the current folder)."""
    return str(d.path.parent) if d.path is not None else None


def _field_hint(cls: type, name: Any) -> str:
    f = cls.Params.model_fields.get(name) if isinstance(name, str) else None
    if f is None or not f.description:
        return ""
    return f"{name}: {f.description}"


def elaborate(d: Diagram, overrides: dict[str, Any] | None = None) -> Elaborated:
    """Evaluate params and flatten `d`; `overrides` maps 'param' or 'block.param' to values.

    Every expression evaluated here shares one `expr_cost` budget (engine/base/limits.py).
    """
    with limits.metering():
        return _elaborate(d, dict(overrides or {}))[0]


def _at(path: str, resolve: Callable[..., Endpoint], *args: Any) -> Endpoint:
    """`resolve(*args)`; a DiagramError that names no block or port is given `path` (the input
    port, or the record column, whose reference failed)."""
    try:
        return resolve(*args)
    except DiagramError as exc:
        if not exc.path:
            exc.path = path
        raise


def _top_scope(d: Diagram, overrides: dict[str, Any]) -> Scope:
    """The scope of `d`'s own params, with the undotted `overrides` (each checked to be one)."""
    top_over = {k: v for k, v in overrides.items() if "." not in k}
    for k in top_over:
        if k not in d.params:
            near = difflib.get_close_matches(k, list(d.params), n=1)
            raise DiagramError(f"{origin_label(k)}: the diagram has no param '{k}'", origin_loc(k),
                               hint=f"did you mean '{near[0]}'?" if near else
                               f"params: {', '.join(d.params) or 'none'}; use 'block.param' for a "
                               "block's parameter")
    return Scope(d.params, d.file, {k: d.params.loc_of(k) for k in d.params}, overrides=top_over,
                 override_locs={k: _value_origin(k, v) for k, v in top_over.items()}, folder=_folder(d))


def _elaborate(d: Diagram, overrides: dict[str, Any]) -> tuple[Elaborated, "_Elaborator"]:
    """The elaboration, and the elaborator that made it (what each block read: engine/plan/batchelab.py)."""
    scope = _top_scope(d, overrides)
    el = _Elaborator({k: v for k, v in overrides.items() if "." in k})
    values = scope.evaluate_all()
    top = el.level(d, "", scope, None)
    for fb, lvl, refs in el.pending:
        ports = [p.name for p in fb.block.input_ports()]
        fb.inputs = [_at(f"{fb.path}.{port}", el.endpoint, lvl, r) for port, r in zip(ports, refs)]
        fb.input_locs = [r.loc for r in refs]
    unused = [k for k in el.overrides if k not in el.used]
    if unused:
        key = unused[0]
        head = key.rpartition(".")[0]
        raise DiagramError(f"{origin_label(key)}: there is no block '{head}'", origin_loc(key),
                           hint="blocks: " + ", ".join(sorted(b.path for b in el.blocks))[:400])
    record = [(col, _at(f"record.{col}", el.endpoint, top, ref), ref.loc) for col, ref in d.record]
    aliases = {}
    for (path, port), (lvl, ref) in el.aliases.items():
        if not path.endswith("." + port):  # a subsystem output, e.g. controller.vertical.thrust
            aliases[f"{path}.{port}"] = el.endpoint(lvl, ref)
    return Elaborated(el.blocks, record, values, scope, aliases), el
