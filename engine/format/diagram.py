"""Loading diagram files (format version 1) into checked `Diagram` objects.

`load` reads the YAML safely, checks the document's structure (known keys, block
types, parameter names, references written as strings) and loads subsystem files
relative to the file that names them. Values are not evaluated here: that is
`compile`'s job, because params can be overridden.

The loader checks the top level, ``params``, ``simulation`` and ``blocks`` itself; the other
sections have a module each: ``record:`` (`format.record`), ``plots:`` (`format.plots`),
``metrics:`` (`format.metrics`), ``layout:`` (`format.positions`). Signal references are
`format.refs`', the shape checks they share `format.checks`'.
"""
from __future__ import annotations

import errno
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..base import limits, names
from ..model import registry
from ..base.errors import DiagramError, DiagramWarning, Location
from ..model.solvers import SOLVER_NAMES as SOLVERS
from .checks import check_keys, expect_mapping, kind_of, near
from .plots import PlotSpec, parse_plots
from .positions import parse_layout
from .record import parse_record
from .refs import Ref, parse_ref
from .yamlio import LocDict, LocList, parse_yaml, read_yaml_file

FORMAT_VERSION = 1
TOP_KEYS = ("blockrun", "name", "description", "params", "simulation", "blocks", "record", "plots", "metrics",
            "layout")
SIM_KEYS = ("t_end", "dt", "solver")
BLOCK_KEYS = ("type", "inputs")
#: why each kind of name is restricted (the hint of its error); the rule itself is names.py's
WHY_BLOCK = "block names are used in references like 'name.port' and in generated code"
WHY_PARAM = "param names are used in expressions"
WHY_PORT = "port names are identifiers"
WHY_DIAGRAM = "the name is the output folder's name (out/<name>/)"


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
        data = expect_mapping(data, root_loc, "a diagram", hint="a diagram starts with 'blockrun: 1'")
        check_keys(data, TOP_KEYS, "the diagram")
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
        params = expect_mapping(params, data.loc_of("params"), "'params'")
        for key, value in params.items():
            names.check(names.IDENTIFIER, key, params.key_loc(key), "param name", WHY_PARAM)
            if key.startswith("_"):
                raise DiagramError(f"param name {key!r} may not start with '_'", params.key_loc(key))
            if not isinstance(value, (int, float, str, list)) or value is None:
                raise DiagramError(f"param '{key}' must be a number, an expression or a list, "
                                   f"not {kind_of(value)}", params.loc_of(key))

        sim = data.get("simulation", None)
        if sim is None:
            sim = LocDict()
            sim.loc, sim.key_locs, sim.value_locs = data.loc, {}, {}
        sim = expect_mapping(sim, data.loc_of("simulation"), "'simulation'")
        check_keys(sim, SIM_KEYS, "'simulation'")
        if "solver" in sim and sim["solver"] not in SOLVERS:
            raise DiagramError(f"unknown solver {sim['solver']!r}", sim.loc_of("solver"),
                               hint=near(sim["solver"], SOLVERS) or "solvers: " + ", ".join(SOLVERS))

        if "blocks" not in data:
            raise DiagramError("missing 'blocks' section", data.loc, hint="a diagram needs at least one block")
        blocks_raw = expect_mapping(data["blocks"], data.loc_of("blocks"), "'blocks'",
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

        record, record_units = parse_record(data["record"], data.loc_of("record")) if "record" in data else ([], {})
        plots = parse_plots(data["plots"], data.loc_of("plots"), [c for c, _ in record]) if "plots" in data else {}
        metrics = {}
        if "metrics" in data:
            from .metrics import parse_metrics
            metrics = parse_metrics(data["metrics"], data.loc_of("metrics"), [c for c, _ in record], list(params))
        layout = parse_layout(data["layout"], data.loc_of("layout"), blocks_raw) if "layout" in data else {}
        return Diagram(file=file, path=path, name=name.strip(), description=description, params=params,
                       simulation=sim, blocks=blocks, record=record, loc=data.loc, plots=plots, metrics=metrics,
                       record_units=record_units, layout=layout,
                       record_loc=data.key_loc("record") if "record" in data else None)

    def block(self, bname: Any, bdata: Any, parent: LocDict, file: str, path: Path | None) -> BlockSpec:
        loc = parent.key_loc(bname)
        names.check(names.IDENTIFIER, bname, loc, "block name", WHY_BLOCK, fallback="block")
        bdata = expect_mapping(bdata, parent.loc_of(bname), f"block '{bname}'",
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
                close = near(key, list(fields) + list(BLOCK_KEYS))
                allowed = ", ".join(list(fields) + ["inputs"]) if fields else "inputs"
                raise DiagramError(f"unknown parameter '{key}' for a {tname} block", bdata.key_loc(key),
                                   path=bname, hint=close or f"{tname} takes: {allowed}")
            params[key] = value
        inputs: list[Ref] | dict[str, Ref] | None = None
        raw_inputs = bdata.get("inputs", None)
        inputs_loc = bdata.loc_of("inputs") if "inputs" in bdata else bdata.loc
        if raw_inputs is not None:
            if isinstance(raw_inputs, str):
                inputs = [parse_ref(raw_inputs, inputs_loc, f"block '{bname}': input")]
            elif isinstance(raw_inputs, LocList):
                inputs = [parse_ref(v, raw_inputs.loc_of(i), f"block '{bname}': input {i + 1}")
                          for i, v in enumerate(raw_inputs)]
            elif isinstance(raw_inputs, LocDict):
                inputs = {}
                for port, v in raw_inputs.items():
                    names.check(names.IDENTIFIER, port, raw_inputs.key_loc(port), "input port name",
                                WHY_PORT, path=bname, fallback="port")
                    inputs[port] = parse_ref(v, raw_inputs.loc_of(port), f"block '{bname}': input '{port}'")
            else:
                raise DiagramError(f"block '{bname}': 'inputs' must be a list of signals or a mapping "
                                   f"port: signal, not {kind_of(raw_inputs)}", inputs_loc)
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
            expect_mapping(sub_params, spec.param_loc("params"), f"subsystem '{spec.name}': 'params'")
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
