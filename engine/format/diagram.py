"""Loading diagram files (format version 1) into checked `Diagram` objects.

`load` reads the YAML safely, checks the document's structure (known keys, block
types, parameter names, references written as strings) and loads subsystem files
relative to the file that names them. Values are not evaluated here: that is
`compile`'s job, because params can be overridden.
"""
from __future__ import annotations

import difflib
import errno
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..base import limits, names
from ..model import registry
from ..base.errors import DiagramError, DiagramWarning, Location
from ..model.solvers import SOLVER_NAMES as SOLVERS
from ..base.units import UNIT_CHARS
from .yamlio import LocDict, LocList, parse_yaml, read_yaml_file

FORMAT_VERSION = 1
TOP_KEYS = ("blockrun", "name", "description", "params", "simulation", "blocks", "record", "plots", "metrics",
            "layout")
SIM_KEYS = ("t_end", "dt", "solver")
PLOT_KINDS = ("time", "xy", "xyz")
PLOT_KEYS = {"time": ("kind", "title", "panels"), "xy": ("kind", "title", "x", "y", "unit"),
             "xyz": ("kind", "title", "x", "y", "z", "unit")}
PANEL_KEYS = ("signals", "commanded", "label", "unit")
BLOCK_KEYS = ("type", "inputs")
#: why each kind of name is restricted (the hint of its error); the rule itself is names.py's
WHY_BLOCK = "block names are used in references like 'name.port' and in generated code"
WHY_PARAM = "param names are used in expressions"
WHY_PORT = "port names are identifiers"
WHY_COLUMN = "column names are written into CSV headers that spreadsheets open"
WHY_DIAGRAM = "the name is the output folder's name (out/<name>/)"
WHY_FIGURE = "the name is the figure's file name (position -> position.png)"
_ELEMENT = re.compile(r"^(.*)\[([0-9]+)\]$")


def _near(word: str, options: Any) -> str:
    near = difflib.get_close_matches(str(word), [str(o) for o in options], n=1)
    return f"did you mean '{near[0]}'?" if near else ""


@dataclass
class Ref:
    """A signal reference as written (``block``, ``block.port``, ``sub.block.port``)."""

    text: str
    loc: Location


@dataclass
class BlockSpec:
    """One entry of a diagram's ``blocks`` section, checked but not evaluated."""

    name: str
    type: str
    cls: type
    loc: Location
    data: LocDict
    params: dict[str, Any]
    inputs: list[Ref] | dict[str, Ref] | None
    inputs_loc: Location
    sub: "Diagram | None" = None

    def param_loc(self, name: str) -> Location:
        return self.data.loc_of(name) if name in self.data else self.loc


@dataclass
class PanelSpec:
    """One panel of a time plot: record columns drawn against time on one axis.

    ``commanded[i]``, if given, is the set point of ``signals[i]`` (drawn dashed in its colour)."""

    signals: list[str]
    commanded: list[str]
    label: str
    unit: str
    loc: Location
    signal_locs: dict[str, Location] = field(default_factory=dict)


@dataclass
class PlotSpec:
    """One entry of a diagram's ``plots`` section: one figure (``time``, ``xy`` or ``xyz``)."""

    name: str
    kind: str
    title: str
    loc: Location
    panels: list[PanelSpec] = field(default_factory=list)     # kind 'time'
    axes: dict[str, str] = field(default_factory=dict)        # kind 'xy'/'xyz': 'x', 'y', 'z' -> column
    unit: str = ""                                            # kind 'xy'/'xyz'
    signal_locs: dict[str, Location] = field(default_factory=dict)


@dataclass
class Diagram:
    """A loaded, structurally checked diagram (and, through its blocks, its subsystems)."""

    file: str
    path: Path | None
    name: str
    description: str
    params: LocDict
    simulation: LocDict
    blocks: dict[str, BlockSpec]
    record: list[tuple[str, Ref]]
    loc: Location
    source_text: str = ""
    includes: list[str] = field(default_factory=list)
    plots: dict[str, PlotSpec] = field(default_factory=dict)
    #: the 'metrics:' section: one number per run from the recorded signals (engine/format/metrics.py)
    metrics: dict[str, Any] = field(default_factory=dict)
    record_loc: Location | None = None   # the 'record:' section, for errors about what a run records
    record_units: dict[str, str] = field(default_factory=dict)  # units stated in 'record' entries
    #: the editor's block positions ('layout:'), ignored by simulation
    layout: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: what `load` found questionable, on the top diagram: in its file and its subsystem files
    warnings: list[DiagramWarning] = field(default_factory=list)

    def sim_value(self, key: str, default: Any) -> Any:
        return self.simulation.get(key, default)

    def sim_loc(self, key: str) -> Location:
        return self.simulation.loc_of(key) if key in self.simulation else self.simulation.loc


def _expect_mapping(value: Any, loc: Location, what: str, hint: str = "") -> LocDict:
    if not isinstance(value, LocDict):
        raise DiagramError(f"{what} must be a mapping (key: value), not {_kind(value)}", loc, hint=hint)
    return value


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "empty"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    return "a string"


def _check_keys(d: LocDict, allowed: tuple, what: str) -> None:
    for key in d:
        if key not in allowed:
            near = _near(key, allowed)
            raise DiagramError(f"unknown key '{key}' in {what}", d.key_loc(key),
                               hint=near or "allowed keys: " + ", ".join(allowed))


def _is_ref(text: str) -> bool:
    """'block', 'block.port', 'sub.block.port': identifiers joined by dots."""
    return all(names.is_valid(names.IDENTIFIER, part) for part in text.split("."))


def _ref(value: Any, loc: Location, what: str) -> Ref:
    if not isinstance(value, str) or not _is_ref(value.strip()):
        raise DiagramError(f"{what} must be a signal reference like 'block' or 'block.port', "
                           f"not {value!r}", loc,
                           hint="a reference names a block, optionally followed by '.port'")
    return Ref(value.strip(), loc)


RECORD_ENTRY_KEYS = ("signal", "unit")


def _record_entry(value: Any, loc: Location, what: str) -> tuple[Ref, str]:
    """A record entry: a signal reference, or ``{signal: ref, unit: text}``."""
    if not isinstance(value, LocDict):
        return _ref(value, loc, what), ""
    for key in value:
        if key not in RECORD_ENTRY_KEYS:
            raise DiagramError(f"{what}: unknown key {key!r}", value.key_loc(key),
                               hint="a record entry is a signal, or {signal: <signal>, unit: <unit>}")
    if "signal" not in value:
        raise DiagramError(f"{what} has no 'signal'", value.loc, hint="write {signal: <signal>, unit: <unit>}")
    unit = value.get("unit", "")
    if not isinstance(unit, str) or len(unit) > UNIT_CHARS or not unit.isprintable():
        raise DiagramError(f"{what}: 'unit' must be a short text such as m, rad/s or -, not {unit!r}",
                           value.loc_of("unit"))
    return _ref(value["signal"], value.loc_of("signal"), what), unit.strip()


def _plot_signal(value: Any, loc: Location, columns: list[str], what: str) -> str:
    """A record column name, or 'column[i]' for one element of a vector column."""
    if not isinstance(value, str) or not value.strip():
        raise DiagramError(f"{what} must be the name of a 'record' column, not {_kind(value)}", loc)
    name = value.strip()
    m = _ELEMENT.match(name)
    base = m.group(1) if m and name not in columns else name
    if base not in columns:
        near = _near(base, columns)
        raise DiagramError(f"{what}: '{name}' is not a 'record' column", loc,
                           hint=near or ("record columns: " + ", ".join(columns) if columns else
                                         "plots draw recorded signals: add it to 'record'"))
    return name


def _plots(raw: Any, loc: Location, columns: list[str]) -> dict[str, PlotSpec]:
    raw = _expect_mapping(raw, loc, "'plots'", hint="write one 'figure_name: {panels: [...]}' entry per figure")
    plots: dict[str, PlotSpec] = {}
    n_panels = 0
    for fname, fdata in raw.items():
        floc = raw.key_loc(fname)
        names.check(names.FILE_NAME, fname, floc, "plot name", WHY_FIGURE, fallback="figure")
        fdata = _expect_mapping(fdata, raw.loc_of(fname), f"plot '{fname}'",
                                hint="write {panels: [{signals: [...], label: ..., unit: ...}]}")
        kind = fdata.get("kind", "time")
        if kind not in PLOT_KINDS:
            raise DiagramError(f"plot '{fname}': unknown kind {kind!r}", fdata.loc_of("kind"),
                               hint=_near(kind, PLOT_KINDS) or "kinds: " + ", ".join(PLOT_KINDS))
        _check_keys(fdata, PLOT_KEYS[kind], f"plot '{fname}' (kind {kind})")
        title = fdata.get("title", "")
        if not isinstance(title, str):
            raise DiagramError(f"plot '{fname}': 'title' must be a string", fdata.loc_of("title"))
        _check_text_length(title, fdata.loc_of("title"), f"plot '{fname}': 'title'")
        spec = PlotSpec(name=fname, kind=kind, title=title.strip(), loc=floc)
        if kind == "time":
            if "panels" not in fdata:
                raise DiagramError(f"plot '{fname}' has no 'panels'", fdata.loc,
                                   hint="add 'panels: [{signals: [z, z_d], label: altitude, unit: m}]'")
            panels = fdata["panels"]
            if not isinstance(panels, LocList) or not panels:
                raise DiagramError(f"plot '{fname}': 'panels' must be a non-empty list", fdata.loc_of("panels"),
                                   hint="one entry per panel, stacked on a shared time axis")
            for i, pdata in enumerate(panels):
                n_panels = _count_panel(n_panels, panels.loc_of(i))
                spec.panels.append(_panel(pdata, panels.loc_of(i), columns, f"plot '{fname}', panel {i + 1}"))
        else:
            n_panels = _count_panel(n_panels, floc)
            for axis in kind:
                if axis not in fdata:
                    raise DiagramError(f"plot '{fname}' (kind {kind}) needs '{axis}:' (a record column)",
                                       fdata.loc, hint=f"for example {axis}: {axis}")
                spec.axes[axis] = _plot_signal(fdata[axis], fdata.loc_of(axis), columns,
                                               f"plot '{fname}': '{axis}'")
                spec.signal_locs[spec.axes[axis]] = fdata.loc_of(axis)
            spec.unit = _unit(fdata, f"plot '{fname}'")
        plots[fname] = spec
    return plots


def _count_panel(n: int, loc: Location) -> int:
    """One more panel; past the 'plot_panels' limit, a located error at it."""
    if n + 1 > limits.get("plot_panels"):
        raise DiagramError(f"'plots' has more than {limits.get('plot_panels'):,} panels", loc,
                           hint="split the figures across runs, or " + limits.how_to_raise("plot_panels"))
    return n + 1


def _check_text_length(text: str, loc: Location, what: str) -> None:
    if len(text) > limits.get("text_length"):
        raise DiagramError(f"{what} is longer than {limits.get('text_length'):,} characters", loc,
                           hint="shorten it (it is drawn on one line); " + limits.how_to_raise("text_length"))


def _unit(d: LocDict, what: str) -> str:
    if "unit" not in d:
        raise DiagramError(f"{what} needs 'unit:' (shown on the axis)", d.loc,
                           hint="for example unit: m, or unit: deg (radians converted), or unit: '-'")
    unit = d["unit"]
    if not isinstance(unit, str) or not unit.strip():
        raise DiagramError(f"{what}: 'unit' must be a non-empty string", d.loc_of("unit"),
                           hint="quote units YAML would read otherwise, e.g. unit: '-'")
    return unit.strip()


def _panel(pdata: Any, loc: Location, columns: list[str], what: str) -> PanelSpec:
    pdata = _expect_mapping(pdata, loc, what, hint="write {signals: [z, z_d], label: altitude, unit: m}")
    _check_keys(pdata, PANEL_KEYS, what)
    names: dict[str, list[str]] = {}
    locs: dict[str, Location] = {}
    for key in ("signals", "commanded"):
        value = pdata.get(key, None)
        if value is None:
            names[key] = []
            continue
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list) or not items:
            raise DiagramError(f"{what}: '{key}' must be a record column or a non-empty list of them",
                               pdata.loc_of(key))
        out = []
        for j, item in enumerate(items):
            iloc = items.loc_of(j) if isinstance(items, LocList) else pdata.loc_of(key)
            out.append(_plot_signal(item, iloc, columns, f"{what}: '{key}'"))
            locs.setdefault(out[-1], iloc)
        names[key] = out
    if not names["signals"]:
        raise DiagramError(f"{what} has no 'signals'", pdata.loc, hint="add 'signals: [<record column>, ...]'")
    if names["commanded"] and len(names["commanded"]) != len(names["signals"]):
        raise DiagramError(f"{what}: 'commanded' has {len(names['commanded'])} entries but 'signals' has "
                           f"{len(names['signals'])}", pdata.loc_of("commanded"),
                           hint="commanded[i] is the set point of signals[i]: give one per signal")
    label = pdata.get("label", ", ".join(names["signals"]))
    if not isinstance(label, str) or not label.strip():
        raise DiagramError(f"{what}: 'label' must be a non-empty string", pdata.loc_of("label"))
    _check_text_length(label, pdata.loc_of("label") if "label" in pdata else loc, f"{what}: 'label'")
    return PanelSpec(signals=names["signals"], commanded=names["commanded"], label=label.strip(),
                     unit=_unit(pdata, what), loc=loc, signal_locs=locs)


def _resolve(path: Path, at: Location) -> Path:
    """`path` made absolute with its symbolic links followed; a loop of links or a NUL byte in
    the path is a DiagramError at `at` (the include, or the file given on the command line)."""
    if "\0" in str(path):
        raise DiagramError("the path contains a NUL byte", at, hint="check how the path was written")
    try:
        return path.resolve()
    except (RuntimeError, OSError) as exc:  # RuntimeError: Python < 3.13's "Symlink loop"
        reason = "a loop of symbolic links" if isinstance(exc, RuntimeError) or exc.errno == errno.ELOOP \
            else (exc.strerror or str(exc))
        raise DiagramError(f"cannot follow the path {str(path)!r}: {reason}", at,
                           hint="check the symbolic links along the path (ls -l)") from None


def _layout(raw: Any, loc: Location, blocks: LocDict) -> dict[str, tuple[float, float]]:
    """The 'layout' section: where the editor draws each block of this diagram, ``BLOCK: [x, y]``
    (canvas units, x to the right, y down). Simulation ignores it; its shape is checked."""
    raw = _expect_mapping(raw, loc, "'layout'", hint="write one 'block: [x, y]' entry per block")
    positions = {}
    for bname, pos in raw.items():
        if bname not in blocks:
            near = _near(bname, blocks)
            raise DiagramError(f"'layout' names block '{bname}', which this diagram does not have",
                               raw.key_loc(bname), hint=near or "remove the entry, or rename it to a block's name")
        if not _is_position(pos):
            n = len(pos) if isinstance(pos, list) else 0
            shown = (f"a list of {n} value{'s' * (n != 1)}" if isinstance(pos, list) and n != 2 else
                     repr(list(pos)) if isinstance(pos, list) else _kind(pos))
            raise DiagramError(f"'layout' of block '{bname}' must be a position [x, y] of two finite numbers, "
                               f"not {shown}", raw.loc_of(bname), hint="for example [120, 40]")
        positions[bname] = (float(pos[0]), float(pos[1]))
    return positions


def _is_position(pos: Any) -> bool:
    return (isinstance(pos, list) and len(pos) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in pos))


class _Loader:
    def __init__(self, texts: dict[str, str] | None = None) -> None:
        self.texts = dict(texts or {})  # resolved path -> text to read instead of the file's
        self.stack: list[str] = []
        self.count = 0
        self.including: Location | None = None
        self.warnings: list[DiagramWarning] = []  # of every file loaded, in load order

    def load_file(self, path: Path, shown: str, at: Location | None = None) -> Diagram:
        key = str(_resolve(path, at or Location(shown)))
        if key in self.stack:
            chain = " -> ".join(Path(p).name for p in self.stack[self.stack.index(key):] + [key])
            raise DiagramError(f"subsystem files include each other: {chain}", at or Location(shown),
                               hint="a subsystem cannot contain itself")
        if len(self.stack) >= limits.get("include_depth"):
            raise DiagramError(f"subsystems nest deeper than {limits.get('include_depth')} files",
                               at or Location(shown), hint=limits.how_to_raise("include_depth"))
        self.including = at  # where count_blocks points when this file's blocks pass the limit
        if key in self.texts:
            data = parse_yaml(self.texts[key], shown, require_mapping=True, inspect=self.count_blocks,
                              warnings=self.warnings)
        else:
            data = read_yaml_file(path, shown, require_mapping=True, inspect=self.count_blocks,
                                  warnings=self.warnings)
        self.stack.append(key)
        try:
            d = self.build(data, shown, path, top=not self.stack[:-1])
        finally:
            self.stack.pop()
        return d

    def count_blocks(self, root: Any, locate: Any) -> None:
        """Refuse a file whose 'blocks' would pass the 'blocks' limit before it is built (the
        count also includes the blocks of the subsystem files loaded so far)."""
        limit = limits.get("blocks")
        for knode, vnode in getattr(root, "value", ()):
            if getattr(knode, "value", None) == "blocks" and isinstance(vnode.value, list):
                over = limit - self.count
                if len(vnode.value) > over:
                    if self.including is not None and len(vnode.value) <= limit:
                        # this file alone is fine: the include that adds it once too often is the culprit
                        raise DiagramError(f"the diagram has more than {limit:,} blocks: {self.count:,} before "
                                           f"this include, and its file adds {len(vnode.value):,}",
                                           self.including, hint=limits.how_to_raise("blocks"))
                    raise DiagramError(f"the diagram has more than {limit:,} blocks",
                                       locate(vnode.value[max(over, 0)][0]), hint=limits.how_to_raise("blocks"))

    def build(self, data: Any, file: str, path: Path | None, top: bool = True,
              default_name: str | None = None) -> Diagram:
        root_loc = data.loc if isinstance(data, (LocDict, LocList)) else Location(file, 1, 1)
        data = _expect_mapping(data, root_loc, "a diagram", hint="a diagram starts with 'blockrun: 1'")
        _check_keys(data, TOP_KEYS, "the diagram")
        if "blockrun" not in data:
            raise DiagramError("missing 'blockrun: 1' (the format version)", data.loc,
                               hint="add 'blockrun: 1' as the first line")
        version = data["blockrun"]
        if version != FORMAT_VERSION or isinstance(version, bool):
            raise DiagramError(f"unsupported format version {version!r}; this blockrun reads version "
                               f"{FORMAT_VERSION}", data.loc_of("blockrun"), hint="write 'blockrun: 1'")
        # a name the file does not write is made safe rather than refused ('my flight.yaml'
        # runs into out/my_flight/); a name it writes must follow the rule
        name = data.get("name", default_name or names.safe_spelling(names.FILE_NAME, path.stem if path else "",
                                                                    "diagram"))
        if not isinstance(name, str) or not name.strip():
            raise DiagramError("'name' must be a non-empty string", data.loc_of("name"))
        names.check(names.FILE_NAME, name, data.loc_of("name") if "name" in data else data.loc,
                    "diagram name", WHY_DIAGRAM, fallback="diagram")
        description = data.get("description", "")
        if not isinstance(description, str):
            raise DiagramError("'description' must be a string", data.loc_of("description"))

        params = data.get("params", None)
        if params is None:
            params = LocDict()
            params.loc, params.key_locs, params.value_locs = data.loc, {}, {}
        params = _expect_mapping(params, data.loc_of("params"), "'params'")
        for key, value in params.items():
            names.check(names.IDENTIFIER, key, params.key_loc(key), "param name", WHY_PARAM)
            if key.startswith("_"):
                raise DiagramError(f"param name {key!r} may not start with '_'", params.key_loc(key))
            if not isinstance(value, (int, float, str, list)) or value is None:
                raise DiagramError(f"param '{key}' must be a number, an expression or a list, "
                                   f"not {_kind(value)}", params.loc_of(key))

        sim = data.get("simulation", None)
        if sim is None:
            sim = LocDict()
            sim.loc, sim.key_locs, sim.value_locs = data.loc, {}, {}
        sim = _expect_mapping(sim, data.loc_of("simulation"), "'simulation'")
        _check_keys(sim, SIM_KEYS, "'simulation'")
        if "solver" in sim and sim["solver"] not in SOLVERS:
            raise DiagramError(f"unknown solver {sim['solver']!r}", sim.loc_of("solver"),
                               hint=_near(sim["solver"], SOLVERS) or "solvers: " + ", ".join(SOLVERS))

        if "blocks" not in data:
            raise DiagramError("missing 'blocks' section", data.loc, hint="a diagram needs at least one block")
        blocks_raw = _expect_mapping(data["blocks"], data.loc_of("blocks"), "'blocks'",
                                     hint="write one 'name: {type: ..., ...}' entry per block")
        if not blocks_raw:
            raise DiagramError("'blocks' is empty", data.loc_of("blocks"), hint="add at least one block")
        blocks: dict[str, BlockSpec] = {}
        for bname, bdata in blocks_raw.items():
            self.count += 1
            if self.count > limits.get("blocks"):
                raise DiagramError(f"the diagram has more than {limits.get('blocks'):,} blocks",
                                   blocks_raw.key_loc(bname), hint=limits.how_to_raise("blocks"))
            blocks[bname] = self.block(bname, bdata, blocks_raw, file, path)

        record: list[tuple[str, Ref]] = []
        record_units: dict[str, str] = {}
        rec = data.get("record", None)
        if rec is not None:
            if isinstance(rec, LocList):
                for i, item in enumerate(rec):
                    r, unit = _record_entry(item, rec.loc_of(i), "a 'record' entry")
                    if r.text == "time":
                        raise DiagramError("'time' is the name of the time column; record this signal "
                                           "under another name ('record: {t: time}')", r.loc)
                    record.append((r.text, r))
                    if unit:
                        record_units[r.text] = unit
            else:
                rec = _expect_mapping(rec, data.loc_of("record"), "'record'",
                                      hint="write 'column: signal' pairs, or a list of signals")
                for col, item in rec.items():
                    names.check(names.COLUMN, col, rec.key_loc(col), "record column name", WHY_COLUMN,
                                fallback="column")
                    if col == "time":
                        raise DiagramError("'time' is the name of the time column; choose another column name",
                                           rec.key_loc(col))
                    r, unit = _record_entry(item, rec.loc_of(col), f"record column '{col}'")
                    record.append((col, r))
                    if unit:
                        record_units[col] = unit
            seen: dict[str, Location] = {}
            for col, r in record:
                if col in seen:
                    raise DiagramError(f"record column '{col}' appears twice", r.loc)
                seen[col] = r.loc
        plots = _plots(data["plots"], data.loc_of("plots"), [c for c, _ in record]) if "plots" in data else {}
        metrics = {}
        if "metrics" in data:
            from .metrics import parse_metrics
            metrics = parse_metrics(data["metrics"], data.loc_of("metrics"), [c for c, _ in record], list(params))
        layout = _layout(data["layout"], data.loc_of("layout"), blocks_raw) if "layout" in data else {}
        return Diagram(file=file, path=path, name=name.strip(), description=description, params=params,
                       simulation=sim, blocks=blocks, record=record, loc=data.loc, plots=plots, metrics=metrics,
                       record_units=record_units, layout=layout,
                       record_loc=data.key_loc("record") if "record" in data else None)

    def block(self, bname: Any, bdata: Any, parent: LocDict, file: str, path: Path | None) -> BlockSpec:
        loc = parent.key_loc(bname)
        names.check(names.IDENTIFIER, bname, loc, "block name", WHY_BLOCK, fallback="block")
        bdata = _expect_mapping(bdata, parent.loc_of(bname), f"block '{bname}'",
                                hint="write it as {type: TypeName, param: value, inputs: [...]}")
        if "type" not in bdata:
            raise DiagramError(f"block '{bname}' has no 'type'", bdata.loc,
                               hint="add 'type: <BlockType>'; 'blockrun blocks' lists them")
        tname = bdata["type"]
        if not isinstance(tname, str):
            raise DiagramError(f"block '{bname}': 'type' must be a block type name", bdata.loc_of("type"))
        cls = registry.get(tname)
        if cls is None:
            raise DiagramError(f"unknown block type '{tname}'", bdata.loc_of("type"), path=bname,
                               hint=registry.suggest(tname))
        fields = cls.Params.model_fields
        params = {}
        for key, value in bdata.items():
            if key in BLOCK_KEYS:
                continue
            if key not in fields:
                near = _near(key, list(fields) + list(BLOCK_KEYS))
                allowed = ", ".join(list(fields) + ["inputs"]) if fields else "inputs"
                raise DiagramError(f"unknown parameter '{key}' for a {tname} block", bdata.key_loc(key),
                                   path=bname, hint=near or f"{tname} takes: {allowed}")
            params[key] = value
        inputs: list[Ref] | dict[str, Ref] | None = None
        raw_inputs = bdata.get("inputs", None)
        inputs_loc = bdata.loc_of("inputs") if "inputs" in bdata else bdata.loc
        if raw_inputs is not None:
            if isinstance(raw_inputs, str):
                inputs = [_ref(raw_inputs, inputs_loc, f"block '{bname}': input")]
            elif isinstance(raw_inputs, LocList):
                inputs = [_ref(v, raw_inputs.loc_of(i), f"block '{bname}': input {i + 1}")
                          for i, v in enumerate(raw_inputs)]
            elif isinstance(raw_inputs, LocDict):
                inputs = {}
                for port, v in raw_inputs.items():
                    names.check(names.IDENTIFIER, port, raw_inputs.key_loc(port), "input port name",
                                WHY_PORT, path=bname, fallback="port")
                    inputs[port] = _ref(v, raw_inputs.loc_of(port), f"block '{bname}': input '{port}'")
            else:
                raise DiagramError(f"block '{bname}': 'inputs' must be a list of signals or a mapping "
                                   f"port: signal, not {_kind(raw_inputs)}", inputs_loc)
        spec = BlockSpec(name=bname, type=tname, cls=cls, loc=loc, data=bdata, params=params,
                         inputs=inputs, inputs_loc=inputs_loc)
        if tname == "Subsystem":
            spec.sub = self.subsystem(spec, file, path)
        return spec

    def subsystem(self, spec: BlockSpec, file: str, path: Path | None) -> Diagram:
        if "diagram" not in spec.params:
            raise DiagramError(f"subsystem '{spec.name}' needs 'diagram:' (a file path or an inline diagram)",
                               spec.data.loc)
        ref = spec.params["diagram"]
        sub_params = spec.params.get("params", None)
        if sub_params is not None:
            _expect_mapping(sub_params, spec.param_loc("params"), f"subsystem '{spec.name}': 'params'")
        if isinstance(ref, LocDict):
            return self.build(ref, file, path, top=False, default_name=spec.name)
        if not isinstance(ref, str) or not ref.strip():
            raise DiagramError(f"subsystem '{spec.name}': 'diagram' must be a file path or a mapping",
                               spec.param_loc("diagram"))
        base = path.parent if path is not None else Path.cwd()
        target = _resolve(base / ref, spec.param_loc("diagram")) if not Path(ref).is_absolute() else Path(ref)
        shown = str(Path(file).parent / ref) if path is not None else ref
        try:
            return self.load_file(target, shown, spec.param_loc("diagram"))
        except DiagramError as exc:
            if exc.loc.line == 0 and exc.loc.file == shown:  # a file-level problem: point at the include
                if exc.message == "file not found":
                    raise DiagramError(f"subsystem file '{ref}' not found", spec.param_loc("diagram"),
                                       path=spec.name, hint=f"paths are relative to the including file "
                                                            f"(looked for {target})") from None
                raise DiagramError(f"subsystem file '{ref}': {exc.message}", spec.param_loc("diagram"),
                                   path=spec.name, hint=exc.hint) from None
            raise


def load(path: str | Path, texts: dict[str, str] | None = None) -> Diagram:
    """Load a diagram file and its subsystem files; raise `DiagramError` with a location.

    `texts` maps resolved file paths (``str(Path.resolve())``) to text read in place of those
    files' contents: the editor validates unsaved edits this way."""
    p = Path(path)
    loader = _Loader(texts)
    d = loader.load_file(p, str(path))
    d.warnings = list(dict.fromkeys(loader.warnings))  # a file included twice warns once
    top = str(_resolve(p, Location(str(path))))
    if top in loader.texts:
        d.source_text = loader.texts[top]
    else:
        try:
            d.source_text = p.read_text(encoding="utf-8")
        except OSError:
            pass
    return d


def load_text(text: str, file: str = "<diagram>", base_dir: str | Path | None = None) -> Diagram:
    """Load a diagram from YAML text; subsystem paths are relative to `base_dir` (default cwd)."""
    loader = _Loader()
    data = parse_yaml(text, file, require_mapping=True, inspect=loader.count_blocks, warnings=loader.warnings)
    fake_path = Path(base_dir or Path.cwd()) / "__inline__.yaml"
    d = loader.build(data, file, fake_path, default_name="diagram")
    d.path = None if base_dir is None else fake_path
    d.source_text = text
    d.warnings = list(dict.fromkeys(loader.warnings))  # a file included twice warns once
    return d
