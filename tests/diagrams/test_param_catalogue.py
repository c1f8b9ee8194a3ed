"""A bad-input catalogue generated from the block registry: every parameter of every block.

For each registered block type a small *base* diagram is built that uses the block (its
inputs wired to `Constant` blocks of a fitting shape, bool inputs through a `Compare`),
with the params of the block's `example`; `test_base_diagram_is_valid` checks that it
validates with exit 0. Each *case* then puts one bad value on the line of one param of the
block under test and runs ``blockrun validate`` in-process. The contract, as for the
hand-written catalogue in ``bad/`` (`check_output` of ``test_bad_diagrams.py``): exit 2,
nothing on stdout, one ``FILE:LINE:COL: error: ...`` line (plus at most a hint), no
traceback; here LINE must be the bad param's line and the message must name the block
and the param.

Bad values are derived from each field's annotation and metadata (`field_kind`):

- every param: a YAML mapping ``{oops: 1}``, the wrong type for every kind;
- numeric params (Scalar, Vector, Matrix, Array, Timeline rows): an expression with an
  unknown name, and NaN in place of the first number of a valid value; Array params
  (scalar or vector signals) also a matrix;
- integers and port counts: an unknown name and a fraction; port counts also 0 and
  ``MAX_PORTS + 1``;
- Literal choices: a near miss (another case, or a doubled symbol) and an unknown word;
- Boolean params: ``2`` and ``"maybe"`` (no block has one today).

The params' declared constraints (`Bounds`, `Length`: engine/model/constraints.py) add their
bad values (`declared_bad_values`): zero and a negative number where a param must be > 0,
an infinity where it must be finite, a fraction where it must be whole, vectors one element
short and one too long. What no declaration can state (relations between params or between
the elements of one value, string grammars, rules that depend on dt) is in `HAND_WRITTEN`,
grouped by that reason; string params get all their bad values there.
`test_hand_written_cases_are_not_derivable` keeps it so. `CASE_CONTEXT` gives a case the
other params it needs (a Logic ``op: not`` for its ``n``). `test_every_block_and_param_has_cases`
fails when a block or a param is added without cases. `test_edge_number` also puts extreme
numbers (±inf, ±1e308, 1e-300, 1e20) in every numeric param: accepted or refused by the
contract, never a crash.

`Subsystem` is left out: its params (a diagram path or an inline diagram, and param
overrides) are covered by the hand-written cases in ``bad/`` (``subsystem_*.yaml``). So is
`FMU`, whose params need an .fmu file: tests/fmi/test_fmu_block_errors.py has its bad values.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import pytest

from blockrun.engine.base import limits
from blockrun.engine.model import registry
from blockrun.engine.app.cli import main
from blockrun.engine.app.edit.yamltext import number_text
from blockrun.engine.model.constraints import Bounds, declared
from blockrun.engine.model.params import NumericMarker, check_port_count

#: Block types whose params are covered elsewhere (see the module docstring).
EXCLUDED = {"Subsystem", "FMU"}

#: The most ports a parameter may create (the `ports` limit, engine/base/limits.py).
MAX_PORTS = limits.get("ports")

#: The name of the block under test in every generated diagram.
DUT = "under_test"

NAN = float("nan")
INF = float("inf")

#: Input shapes the defaults need where a scalar does not do (a Demux splits a vector in 2,
#: the example Selector picks elements 0 and 2).
INPUT_SHAPES: dict[tuple[str, str], tuple] = {("Demux", "in"): (6,), ("Selector", "in"): (6,),
                                              ("DotProduct", "a"): (3,), ("DotProduct", "b"): (3,),
                                              ("Normalize", "in"): (3,), ("MatrixProduct", "a"): (9,),
                                              ("MatrixProduct", "b"): (9,)}

# Bad values no declaration can state, by reason: {(type, param): {label: value}}. Every other
# constraint is declared on the block's Params (`Bounds`, `Length`, Literal choices, port counts)
# and its bad values are derived (`declared_bad_values`); `test_hand_written_cases_are_not_derivable`
# fails when an entry here becomes a declaration's business.
BETWEEN_PARAMS = "a relation between two params (lower <= upper, a mode that forbids a param, matrix sizes)"
WITHIN_VALUE = "a relation between the elements of one value (increasing times, row lengths, index lists)"
GRAMMAR = "the grammar of a string or name list, checked by its own parser"
NEEDS_DT = "depends on the diagram's base step dt, which the params do not know"
STRUCTURE = "a structural param of the engine (a port's shape, a transfer function's degree)"

# With both limits given, a mismatch is reported at `upper` (so no length case for `lower`).
_LIMITS = {"lower": {"above-upper": 2.0},
           "upper": {"below-lower": -2.0, "length-mismatch": [1.0, 1.0, 1.0]}}

HAND_WRITTEN: dict[str, dict[tuple[str, str], dict[str, Any]]] = {
    GRAMMAR: {
        ("Sum", "signs"): {"not-a-sign": "+*", "empty": "", "too-many": "+" * (MAX_PORTS + 1)},
        ("Product", "ops"): {"not-an-op": "*+", "empty": "", "too-many": "*" * (MAX_PORTS + 1)},
        ("Expression", "expression"): {"syntax": "a +", "unknown-function": "nosuch(a)",
                                       "attribute": "a.__class__"},
        ("Expression", "ports"): {"not-in-expression": ["zz"], "not-names": [1], "missing-port": ["a"]},
        ("Expression", "constant_names"): {"set-by-hand": ["k"]},
        ("Expression", "constant_values"): {"set-by-hand": [1.0]},
    },
    BETWEEN_PARAMS: {
        ("Saturation", "lower"): _LIMITS["lower"],
        ("Saturation", "upper"): _LIMITS["upper"],
        ("DeadZone", "lower"): _LIMITS["lower"],
        ("DeadZone", "upper"): _LIMITS["upper"],
        ("Logic", "n"): {"one": 1, "with-not": 2},
        ("Integrator", "lower"): {"above-initial": 1.0},
        ("Integrator", "upper"): {"below-initial": -1.0, "below-lower": -1.0},
        ("TransferFunction", "initial"): {"wrong-length": [0.0, 0.0]},
        ("StateSpace", "A"): {"not-square": [[-1.0, 0.0]], "empty": [], "ragged": [[-1.0], [0.0, 1.0]]},
        ("StateSpace", "B"): {"wrong-rows": [[1.0], [1.0]], "empty": []},
        ("StateSpace", "C"): {"wrong-columns": [[1.0, 1.0]], "empty": []},
        ("StateSpace", "D"): {"wrong-shape": [[1.0, 1.0]]},
        ("StateSpace", "initial"): {"wrong-length": [0.0, 0.0]},
        ("Demux", "n"): {"disagrees-with-sizes": 3},
        ("Inport", "value"): {"wrong-shape": [1.0, 2.0]},
        ("PositionSensor", "velocity_noise_std"): {"with-differentiate": 0.1},
        ("PositionSensor", "velocity_bias"): {"with-differentiate": 0.1},
        ("Trajectory", "height"): {"not-a-helix": 1.0},          # the example is a figure-eight
        ("Trajectory", "times"): {"not-waypoints": [0.0, 1.0]},
        ("Trajectory", "points"): {"not-waypoints": [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]],
                                   "too-few-rows": [[0.0, 0.0, 0.0]], "two-values": [[0.0, 0.0], [1.0, 1.0]]},
        ("Trajectory", "minimize"): {"not-waypoints": "jerk"},
        ("AttitudeEstimator", "field_world"): {"no-horizontal-part": [0.0, 0.0, -45.0]},
    },
    WITHIN_VALUE: {
        ("Demux", "sizes"): {"empty": [], "zero": [0], "fraction": [2.5, 3.5], "unknown-name": ["nosuch + 1"]},
        ("Selector", "indices"): {"negative": -1, "negative-in-list": [0, -1], "empty": []},
        ("Joystick", "script"): {"short-row": [[0.0, 0.0, 0.0, 0.0]], "empty": [],
                                 "not-increasing": [[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0]],
                                 "stick-out-of-range": [[0.0, 2.0, 0.0, 0.0, 0.0]],
                                 "infinite-time": [[INF, 0.0, 0.0, 0.0, 0.0]]},
        ("Timeline", "times"): {"not-increasing": [1.0, 0.0], "repeated": [0.0, 0.0], "empty": []},
        ("Timeline", "values"): {"too-few-rows": [0.0], "ragged": [[0.0], [1.0, 2.0]], "bare-number": 1.0,
                                 "empty-rows": [[], []]},
        ("Trajectory", "times"): {"not-increasing": [1.0, 0.0], "one-time": [0.0]},
    },
    STRUCTURE: {
        ("TransferFunction", "num"): {"improper": [1.0, 2.0, 3.0], "empty": []},
        ("TransferFunction", "den"): {"leading-zero": [0.0, 1.0], "pure-gain": [1.0], "empty": []},
        ("Inport", "shape"): {"negative": [-1], "zero": [0], "matrix": [2, 3], "not-integers": ["n"]},
    },
    NEEDS_DT: {
        ("GPS", "sample_time"): {"off-the-step": 0.0015},
        ("GPS", "latency"): {"not-whole-steps": 0.0015, "too-long": 1e6},
    },
}


def hand_written(type_name: str, param: str) -> dict[str, Any]:
    """The hand-written bad values of one param (from every reason)."""
    out: dict[str, Any] = {}
    for cases in HAND_WRITTEN.values():
        out.update(cases.get((type_name, param), {}))
    return out


_WAYPOINTS = {"kind": "waypoints", "times": [0.0, 1.0], "points": [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]}

#: Base params the block under test needs for a case beyond its `example` (e.g. a
#: Saturation vector limit to mismatch).
CASE_CONTEXT: dict[tuple[str, str, str], dict[str, Any]] = {
    ("Saturation", "upper", "length-mismatch"): {"lower": [-1.0, -1.0]},
    ("DeadZone", "upper", "length-mismatch"): {"lower": [-1.0, -1.0]},
    ("Logic", "n", "with-not"): {"op": "not"},
    ("Integrator", "upper", "below-lower"): {"lower": -0.5},
    ("Demux", "n", "disagrees-with-sizes"): {"sizes": [3, 3]},
    ("PositionSensor", "velocity_noise_std", "with-differentiate"): {"velocity_mode": "differentiate"},
    ("PositionSensor", "velocity_bias", "with-differentiate"): {"velocity_mode": "differentiate"},
    ("Trajectory", "times", "not-increasing"): _WAYPOINTS,
    ("Trajectory", "times", "one-time"): _WAYPOINTS,
    ("Trajectory", "points", "too-few-rows"): _WAYPOINTS,
    ("Trajectory", "points", "two-values"): _WAYPOINTS,
    ("AttitudeEstimator", "field_world", "no-horizontal-part"): {"use_magnetometer": True},
}

# -- field kinds ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Kind:
    """What a params field accepts, read from its annotation and metadata: `name` is one of
    scalar vector matrix array rows (numeric), integer portcount indices portcounts shape,
    boolean, choice (a Literal of `choices`), string, names (a list of strings)."""

    name: str
    choices: tuple = ()


NUMERIC_KINDS = ("scalar", "vector", "matrix", "array", "rows")
INTEGER_KINDS = ("integer", "portcount", "indices")


def _unannotated(annotation: Any, meta: list) -> tuple[Any, list]:
    """The bare type under Annotated[...], and `meta` with all metadata found on the way."""
    meta = list(meta)
    while get_origin(annotation) is Annotated:
        annotation, *more = get_args(annotation)
        meta.extend(more)
    return annotation, meta


def _is_port_count(meta: list) -> bool:
    return any(getattr(m, "func", None) is check_port_count for m in meta)


def field_kind(field: Any) -> Kind:
    ann, meta = _unannotated(field.annotation, field.metadata)
    if get_origin(ann) in (Union, UnionType) and type(None) in get_args(ann):  # Optional[X]: None is valid
        rest = [a for a in get_args(ann) if a is not type(None)]
        ann, meta = _unannotated(rest[0] if len(rest) == 1 else Union[tuple(rest)], meta)
    origin, args = get_origin(ann), get_args(ann)
    if any(isinstance(m, NumericMarker) for m in meta):
        if ann is float:
            return Kind("scalar")
        if origin in (Union, UnionType):
            return Kind("array")
        if get_origin(args[0]) in (Union, UnionType):
            return Kind("rows")
        return Kind("matrix" if get_origin(args[0]) is list else "vector")
    if ann is int:
        return Kind("portcount" if _is_port_count(meta) else "integer")
    if ann is bool:
        return Kind("boolean")
    if ann is str:
        return Kind("string")
    if origin is Literal:
        return Kind("choice", args)
    if origin in (Union, UnionType) and all(_unannotated(a, [])[0] is int or get_origin(a) is list for a in args):
        return Kind("indices")
    if origin is list:
        item, item_meta = _unannotated(args[0], [])
        if item is str:
            return Kind("names")
        if item is int:
            return Kind("portcounts" if _is_port_count(item_meta) else "shape")
    raise TypeError(f"no bad values known for a param of type {field.annotation!r}: "
                    "teach field_kind() and generic_bad_values() about it")


# -- bad values ----------------------------------------------------------------------------------


def with_first_number(value: Any, number: float) -> Any:
    """`value` with its first number replaced by `number` (None if it holds no number)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return number
    if isinstance(value, list):
        for i, item in enumerate(value):
            replaced = with_first_number(item, number)
            if replaced is not None:
                return value[:i] + [replaced] + value[i + 1:]
    return None


def numeric_value(kind: Kind, valid: Any, number: float) -> Any:
    """A value of this kind holding `number`: `valid` with its first number replaced, or
    the smallest value of the kind when there is no valid value to start from."""
    if valid is not None:
        replaced = with_first_number(valid, number)
        if replaced is not None:
            return replaced
    return {"vector": [number], "rows": [number], "matrix": [[number]]}.get(kind.name, number)


def _near_miss(choices: tuple) -> str:
    """A value that looks like an allowed one but is not: another case, or a symbol doubled."""
    for c in choices:
        for miss in (c.upper(), c.capitalize(), c * 2):
            if miss not in choices:
                return miss
    raise AssertionError(f"no near miss for {choices}")


def bounds_violations(bounds: Bounds) -> dict[str, float]:
    """Numbers just outside a declared `Bounds`: at an open bound, beyond a closed one (one
    unit, or half a unit where that is the allowed `or_value`), the infinities on a side
    without a bound, and a fraction when the numbers must be whole."""
    bad: dict[str, float] = {}
    low = bounds.lower()
    if low is not None:
        if bounds.gt is not None:
            bad["zero" if low == 0 else "at-lower-bound"] = low
        below = low - 1.0 if low - 1.0 != bounds.or_value else low - 0.5
        bad["negative" if low == 0 else "below-lower-bound"] = below
    high = bounds.upper()
    if high is not None:
        if bounds.lt is not None:
            bad["at-upper-bound"] = high
        else:
            bad["positive" if high == 0 else "above-upper-bound"] = high + 1.0
    if bounds.finite or bounds.whole:
        if high is None:
            bad["infinite"] = INF
        if low is None:
            bad["minus-infinite"] = -INF
    if bounds.whole:
        bad["fraction"] = (low or 0.0) + 0.5
    return bad


def declared_bad_values(kind: Kind, valid: Any, field: Any) -> dict[str, Any]:
    """Bad values of a field from its declared `Bounds` and `Length` (engine/model/constraints.py):
    a violating number in place of the first number of a valid value; vectors one element short
    and one too long (and a bare number where the length admits none)."""
    bounds, length = declared(field)
    bad: dict[str, Any] = {}
    if bounds is not None:
        bad.update({label: numeric_value(kind, valid, number) for label, number in bounds_violations(bounds).items()})
    if length is not None:
        element = (_numbers(valid) or [0.5])[0]
        bad["empty" if length.n == 1 else f"{length.n - 1}-elements"] = [element] * (length.n - 1)
        bad[f"{length.n + 1}-elements"] = [element] * (length.n + 1)
        if not length.number:
            bad["bare-number"] = element
    return bad


def _numbers(value: Any) -> list[float]:
    if isinstance(value, bool):
        return []
    if isinstance(value, (int, float)):
        return [float(value)]
    return [n for item in value for n in _numbers(item)] if isinstance(value, list) else []


def generic_bad_values(kind: Kind, valid: Any) -> dict[str, Any]:
    """Bad values every field of this kind must refuse; `valid` is a valid value (or None)."""
    bad: dict[str, Any] = {"mapping": {"oops": 1}}
    if kind.name in NUMERIC_KINDS:
        bad["unknown-name"] = "nosuch + 1"
        bad["nan"] = numeric_value(kind, valid, NAN)
        if kind.name == "array":  # signals are scalars or vectors
            bad["matrix"] = [[1.0, 2.0], [3.0, 4.0]]
    elif kind.name in INTEGER_KINDS:
        bad["unknown-name"] = "nosuch + 1"
        bad["fraction"] = 2.5
        if kind.name == "portcount":
            bad["zero"] = 0
            bad["too-many"] = MAX_PORTS + 1
    elif kind.name == "boolean":
        bad["two"] = 2
        bad["maybe"] = "maybe"
    elif kind.name == "choice":
        bad["near-miss"] = _near_miss(kind.choices)
        bad["unknown-choice"] = "telepathy"
    elif kind.name in ("names", "portcounts"):
        bad["not-a-list"] = 3.5
    elif kind.name == "shape":
        bad["fraction"] = [2.5]
    return bad


# -- diagrams ------------------------------------------------------------------------------------


def flow(value: Any) -> str:
    """`value` as a one-line YAML flow value (in the loader's YAML 1.2 spelling)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return number_text(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(flow(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {flow(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {value!r} as YAML")


def _input_sources(type_name: str, params: dict[str, Any]) -> tuple[list[str], list[str]]:
    """YAML lines of the blocks that feed a `type_name` block with `params`, and its inputs."""
    cls = registry.all_types()[type_name]
    block = cls(cls.Params.model_validate(params))
    lines: list[str] = []
    refs: list[str] = []
    for i, port in enumerate(block.input_ports()):
        shape = port.shape if port.shape is not None else INPUT_SHAPES.get((type_name, port.name), ())
        src = f"src_{i}"
        lines += [f"  {src}:", "    type: Constant", f"    value: {flow(0.5 if shape == () else [0.5] * shape[0])}"]
        if port.dtype == "bool":
            lines += [f"  cond_{i}:", "    type: Compare", '    op: ">"', "    constant: 0.0", f"    inputs: [{src}]"]
            src = f"cond_{i}"
        refs.append(src)
    return lines, refs


def diagram_text(type_name: str, params: dict[str, Any], bad: tuple[str, Any] | None = None) -> tuple[str, int]:
    """A diagram with one `type_name` block, named `DUT`, with the valid `params` and then the
    `bad` (param, value) on a line of its own; returns the text and that line (0: no `bad`)."""
    source_lines, refs = _input_sources(type_name, params)  # wired as with the valid value
    valid = {k: v for k, v in params.items() if bad is None or k != bad[0]}
    lines = ["blockrun: 1", f"name: catalogue_{type_name.lower()}", "simulation:", "  t_end: 0.01", "  dt: 0.001",
             "blocks:", *source_lines, f"  {DUT}:", f"    type: {type_name}"]
    if refs:
        lines.append(f"    inputs: [{', '.join(refs)}]")
    lines += [f"    {name}: {flow(value)}" for name, value in valid.items()]
    if bad is None:
        return "\n".join(lines) + "\n", 0
    lines.append(f"    {bad[0]}: {flow(bad[1])}")
    return "\n".join(lines) + "\n", len(lines)


# -- cases ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    block: str
    param: str
    label: str
    value: Any
    context: tuple = ()  # valid params besides the block's example, as (name, value) pairs

    @property
    def id(self) -> str:
        return f"{self.block}.{self.param}-{self.label}"

    def params(self) -> dict[str, Any]:
        """The block's valid params for this case (the bad one is added by `diagram_text`)."""
        return {**registry.all_types()[self.block].example, **dict(self.context)}


def block_types() -> dict[str, type]:
    return {n: c for n, c in registry.all_types().items() if n not in EXCLUDED}


def valid_value(cls: type, name: str) -> Any:
    """A valid value of param `name`: the example's, else the default (None if required)."""
    if name in cls.example:
        return cls.example[name]
    f = cls.Params.model_fields[name]
    if f.is_required():
        return None
    return f.default_factory() if f.default_factory is not None else f.default


def bad_cases(type_name: str, cls: type) -> list[Case]:
    out = []
    for name, f in cls.Params.model_fields.items():
        kind, valid = field_kind(f), valid_value(cls, name)
        bad = {**generic_bad_values(kind, valid), **declared_bad_values(kind, valid, f), **hand_written(type_name, name)}
        for label, value in bad.items():
            context = CASE_CONTEXT.get((type_name, name, label), {})
            out.append(Case(type_name, name, label, value, tuple(context.items())))
    return out


#: Numbers at the edges of what a float holds: a numeric param may accept or refuse them,
#: but never crash.
EDGE_NUMBERS = {"inf": INF, "minus-inf": -INF, "huge": 1e308, "minus-huge": -1e308, "tiny": 1e-300,
                "huge-int": 10 ** 20}


def edge_cases(type_name: str, cls: type) -> list[Case]:
    out = []
    for name, f in cls.Params.model_fields.items():
        kind = field_kind(f)
        if kind.name in NUMERIC_KINDS + INTEGER_KINDS:
            for label, number in EDGE_NUMBERS.items():
                out.append(Case(type_name, name, label, numeric_value(kind, valid_value(cls, name), number)))
    return out


def _params(cases: list[Case]) -> list:
    """pytest params named by case id."""
    return [pytest.param(c, id=c.id) for c in cases]


ALL_CASES = [case for n, c in block_types().items() for case in bad_cases(n, c)]
ALL_EDGE_CASES = [case for n, c in block_types().items() for case in edge_cases(n, c)]


# -- running -------------------------------------------------------------------------------------


def validate(case: Case, bad: bool, tmp_path: Path,
             capfd: pytest.CaptureFixture[str]) -> tuple[Path, str, int, int, str, str]:
    """Write the case's diagram (with its value when `bad`) and run ``blockrun validate`` on it:
    (path, text, line of the value, exit code, stdout, stderr)."""
    text, line = diagram_text(case.block, case.params(), (case.param, case.value) if bad else None)
    path = tmp_path / f"{case.block}.yaml"
    path.write_text(text)
    try:
        code = main(["validate", str(path)])
    except BaseException as exc:  # the CLI must turn every diagram error into a message and exit 2
        out, err = capfd.readouterr()
        pytest.fail(f"main() raised {type(exc).__name__}: {exc}\n{text}\nstdout:\n{out}\nstderr:\n{err}")
    out, err = capfd.readouterr()
    return path, text, line, code, out, err


def check_refused(path: Path, text: str, code: int, out: str, err: str) -> tuple[int, str]:
    """The contract of a refused diagram (as `check_output` in test_bad_diagrams.py): exit 2,
    nothing on stdout, one located error line and at most a hint, no traceback. Returns the
    error's line number and message."""
    shown = f"{text}\n--- stdout:\n{out}\n--- stderr:\n{err}"
    assert "Traceback" not in out + err, shown
    assert code == 2, f"exit code {code}, expected 2:\n{shown}"
    assert out.strip() == "", f"nothing on stdout for a refused diagram:\n{shown}"
    lines = err.rstrip("\n").split("\n")
    assert 1 <= len(lines) <= 2, f"expected the error and at most a hint line:\n{shown}"
    if len(lines) == 2:
        assert lines[1].startswith("  hint: "), f"second line must be the hint:\n{shown}"
    m = re.match(rf"^{re.escape(str(path))}:(\d+):(\d+): error: (.*)$", lines[0])
    assert m, f"expected '{path}:LINE:COL: error: ...':\n{shown}"
    return int(m.group(1)), m.group(3)


# -- tests ---------------------------------------------------------------------------------------


def _base_variants() -> list:
    """Each block's example, and every case context on top of it."""
    variants = {(c.block, repr(c.context)): c for c in ALL_CASES}
    return [pytest.param(c, id=c.block + "".join(f"-with-{k}" for k, _ in c.context)) for c in variants.values()]


@pytest.mark.parametrize("case", _base_variants())
def test_base_diagram_is_valid(case: Case, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """A case's diagram without its bad value validates: a refusal is the bad value's doing."""
    _, text, _, code, out, err = validate(case, False, tmp_path, capfd)
    assert code == 0 and ": ok (" in out, f"the base diagram is not valid:\n{text}\n{err}"


@pytest.mark.parametrize("case", _params(ALL_CASES))
def test_bad_param(case: Case, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """The bad value is refused at its own line, by a message naming the block and the param."""
    path, text, line, code, out, err = validate(case, True, tmp_path, capfd)
    at, message = check_refused(path, text, code, out, err)
    assert at == line, f"the error points at line {at}, the bad value is on line {line}:\n{text}\n{err}"
    assert DUT in message, f"the error does not name the block '{DUT}':\n{err}"
    assert re.search(rf"\b{re.escape(case.param)}\b", message), f"the error does not name '{case.param}':\n{err}"


@pytest.mark.parametrize("case", _params(ALL_EDGE_CASES))
def test_edge_number(case: Case, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """An extreme number is accepted, or refused by the contract (wherever the error points)."""
    path, text, _, code, out, err = validate(case, True, tmp_path, capfd)
    if code != 0:
        check_refused(path, text, code, out, err)


def test_every_block_and_param_has_cases() -> None:
    """A block or a param added later without cases here fails this test."""
    covered = {(c.block, c.param) for c in ALL_CASES}
    for type_name, cls in registry.all_types().items():
        if type_name in EXCLUDED:
            continue
        for name, f in cls.Params.model_fields.items():
            assert (type_name, name) in covered, f"no bad-input case for {type_name}.{name}"
            if field_kind(f).name in ("string", "names"):  # no generic bad value beyond the type
                assert hand_written(type_name, name), f"give {type_name}.{name} bad values in HAND_WRITTEN"
    assert EXCLUDED <= set(registry.all_types()), "EXCLUDED names a block type that no longer exists"
    for type_name, name in [k for cases in HAND_WRITTEN.values() for k in cases] + [k[:2] for k in CASE_CONTEXT]:
        assert name in registry.all_types()[type_name].Params.model_fields, f"{type_name}.{name} is not a param"
    ids = [c.id for c in ALL_CASES + ALL_EDGE_CASES]
    assert len(ids) == len(set(ids)), "case ids must be unique"


def test_hand_written_cases_are_not_derivable() -> None:
    """A hand-written case is one no declaration states: not a number outside the param's
    declared `Bounds` (that case is derived), nor a label a derived case already has."""
    for reason, cases in HAND_WRITTEN.items():
        assert reason.strip(), "every group of hand-written cases says why it cannot be derived"
        for (type_name, name), bad in cases.items():
            f = registry.all_types()[type_name].Params.model_fields[name]
            kind, valid = field_kind(f), valid_value(registry.all_types()[type_name], name)
            derived = {**generic_bad_values(kind, valid), **declared_bad_values(kind, valid, f)}
            assert not set(bad) & set(derived), f"{type_name}.{name}: {sorted(set(bad) & set(derived))} are derived"
            bounds, _ = declared(f)
            for label, value in bad.items():
                numbers = _numbers(value) if not isinstance(value, str) else []
                assert bounds is None or all(map(bounds.holds, numbers)), \
                    f"{type_name}.{name}-{label} breaks the declared Bounds: it is derived, delete it here"


def test_declared_constraints_give_their_cases() -> None:
    """The derivation itself: what a few declarations turn into."""
    assert bounds_violations(Bounds(gt=0)) == {"zero": 0.0, "negative": -1.0, "infinite": INF}
    assert bounds_violations(Bounds(gt=0, or_value=-1)) == {"zero": 0.0, "negative": -0.5, "infinite": INF}
    assert bounds_violations(Bounds(ge=0, lt=1)) == {"negative": -1.0, "at-upper-bound": 1.0}
    assert bounds_violations(Bounds(ge=0, lt=2 ** 53, whole=True)) == {"negative": -1.0, "at-upper-bound": 2.0 ** 53,
                                                                       "fraction": 0.5}
    assert bounds_violations(Bounds()) == {"infinite": INF, "minus-infinite": -INF}
    cls = registry.all_types()["Magnetometer"]
    bad = declared_bad_values(Kind("array"), valid_value(cls, "field_world"), cls.Params.model_fields["field_world"])
    assert bad == {"infinite": [INF, 0.0, -45.0], "minus-infinite": [-INF, 0.0, -45.0], "2-elements": [20.0, 20.0],
                   "4-elements": [20.0] * 4, "bare-number": 20.0}
