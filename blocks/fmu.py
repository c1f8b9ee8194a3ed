"""The FMU block: a co-simulation FMU (FMI 2.0) inside a diagram, run through FMPy.

Its ports are read from the FMU's modelDescription.xml when the diagram is loaded; its
instances (one per batch row) and their states are `blocks/fmu_runtime.py`'s. FMPy is
imported only when a diagram uses the block (``pip install 'blockrun[fmi]'``).
"""
from __future__ import annotations

import difflib
import functools
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field, ValidationError, ValidationInfo, model_validator
from pydantic.json_schema import SkipJsonSchema
from pydantic_core import InitErrorDetails, PydanticCustomError

from blockrun.engine import INHERIT, ParamsModel, Port, SimulationFault, Vector, register
from blockrun.engine.base import expr as _expr
from blockrun.engine.base import names
from blockrun.engine.model.block import param_error
from blockrun.engine.model.params import refuse_computed

from .discrete import SampleTime, _Sampled
from .fmu_runtime import FmuCallError, FmuRuntime, Variables

PIP_HINT = "the FMU block runs FMUs through FMPy: pip install 'blockrun[fmi]' (or pip install fmpy)"
_TYPES = {"Real": "float", "Integer": "int", "Enumeration": "int", "Boolean": "bool"}
_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<index>[1-9]\d*)\]$")


@dataclass(frozen=True)
class FmuVar:
    """An FMU variable as blockrun sees it: a scalar, or the vector of ``name[1]`` ... ``name[n]``."""

    name: str                # the FMU's name (the base name of a vector)
    port: str                # the port (or param) name: `name` made an identifier
    dtype: str               # float, int or bool
    refs: tuple[tuple[str, int], ...]   # (FMI type, value reference) per element
    unit: str
    description: str
    vector: bool = False     # ``name[1]`` ... ``name[n]``, even for n = 1

    @property
    def shape(self) -> tuple:
        return (len(self.refs),) if self.vector else ()


@dataclass(frozen=True)
class FmuInfo:
    """What the block needs of an FMU's modelDescription.xml."""

    file: Path
    guid: str
    identifier: str
    can_get_set: bool
    only_once: bool
    inputs: tuple[FmuVar, ...]
    outputs: tuple[FmuVar, ...]
    params: dict[str, FmuVar]     # settable parameters, by the name a diagram uses


class FmuError(ValueError):
    def __init__(self, message: str, hint: str = "") -> None:
        super().__init__(message)
        self.message, self.hint = message, hint


def _port_name(name: str) -> str:
    """An FMU name as a port name: every run of other characters than letters, digits and _
    becomes one _ (``sticks.left_x`` -> ``sticks_left_x``, ``der(x)`` -> ``der_x``)."""
    text = re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_") or "v"
    return "v_" + text if text[0].isdigit() or names.problem(names.IDENTIFIER, text) else text


def _group(variables: list, what: str) -> tuple[FmuVar, ...]:
    """Scalars, and ``x[1]`` ... ``x[n]`` (all of them, of one type) as one vector ``x``."""
    elements: dict[str, dict[int, Any]] = {}
    for v in variables:
        m = _ELEMENT.match(v.name)
        if m:
            elements.setdefault(m.group("base"), {})[int(m.group("index"))] = v
    out, done = [], set()
    for v in variables:
        m = _ELEMENT.match(v.name)
        base = m.group("base") if m else None
        members = elements.get(base or "", {})
        if base is not None and base not in done and sorted(members) == list(range(1, len(members) + 1)) \
                and len({_TYPES.get(e.type) for e in members.values()}) == 1:
            done.add(base)
            first = members[1]
            out.append(_var(base, [members[i] for i in sorted(members)], first, vector=True))
        elif base is None or base not in done:
            out.append(_var(v.name, [v], v))
    taken: dict[str, str] = {}
    for var in out if what != "parameters" else ():  # params are named as the FMU names them
        if var.port in taken:
            raise FmuError(f"the FMU's {what} '{taken[var.port]}' and '{var.name}' both become the port "
                           f"name '{var.port}'", "blockrun port names are identifiers (docs/fmi.md, Importing)")
        taken[var.port] = var.name
    return tuple(out)


def _var(name: str, members: list, first: Any, vector: bool = False) -> FmuVar:
    for v in members:
        if v.type not in _TYPES:
            raise FmuError(f"the FMU's variable '{v.name}' is of type {v.type}, which the FMU block does not "
                           "connect (Real, Integer, Enumeration and Boolean only)")
    unit = first.unit or (first.declaredType.unit if first.declaredType is not None else "") or ""
    return FmuVar(name, _port_name(name), _TYPES[first.type], tuple((v.type, v.valueReference) for v in members),
                  unit, (first.description or "").strip(), vector)


@functools.lru_cache(maxsize=32)
def _describe(file: str, mtime_ns: int, size: int) -> FmuInfo:
    try:
        import fmpy
        from fmpy.model_description import read_model_description
    except ImportError:
        raise FmuError("FMPy is not installed", PIP_HINT) from None
    try:
        md = read_model_description(file)
    except Exception as exc:  # FMPy raises many kinds for a broken XML; the message is what matters
        raise FmuError(f"cannot read its modelDescription.xml: {exc}",
                       "an FMU exported by an FMI tool (e.g. 'blockrun export fmu') has a valid one") from None
    if md.fmiVersion != "2.0":
        raise FmuError(f"it is an FMI {md.fmiVersion} FMU; the FMU block runs FMI 2.0 co-simulation FMUs",
                       "export the model as an FMI 2.0 co-simulation FMU")
    cs = md.coSimulation
    if cs is None:
        raise FmuError("it has no co-simulation interface (a model-exchange FMU)",
                       "export it for co-simulation: the FMU block runs the FMU's own solver, one "
                       "communication step at a time")
    binary = f"binaries/{fmpy.platform}/{cs.modelIdentifier}{fmpy.sharedLibraryExtension}"
    with zipfile.ZipFile(file) as z:
        if binary not in z.namelist():
            raise FmuError(f"it has no binary for this platform ({binary})",
                           "build the FMU on this machine (or from its sources/) for this platform")
    mv = md.modelVariables
    params = [v for v in mv if v.causality == "parameter" and v.variability in ("fixed", "tunable")
              and v.type in _TYPES]  # a String parameter is not one a diagram can set
    grouped = _group(params, "parameters")
    return FmuInfo(Path(file), md.guid, cs.modelIdentifier, bool(cs.canGetAndSetFMUstate),
                   bool(cs.canBeInstantiatedOnlyOncePerProcess),
                   _group([v for v in mv if v.causality == "input"], "inputs"),
                   _group([v for v in mv if v.causality == "output"], "outputs"),
                   {p.name: p for p in grouped})


def describe(file: str | Path) -> FmuInfo:
    """The `FmuInfo` of the FMU at `file` (an absolute path), read once per file version."""
    st = Path(file).stat()
    return _describe(str(file), st.st_mtime_ns, st.st_size)


def _error(loc: tuple, message: str, hint: str = "") -> ValidationError:
    error = PydanticCustomError("value_error", "{message}", {"message": message, "hint": hint})
    return ValidationError.from_exception_data("FMU", [InitErrorDetails(type=error, loc=loc, input=None)])


def _find(ref: str, info: ValidationInfo) -> Path:
    scope = (info.context or {}).get("scope")
    folder = getattr(scope, "folder", None)
    path = Path(ref)
    target = path if path.is_absolute() else Path(folder or ".") / path
    if "\0" in ref:
        raise _error(("path",), "the path contains a NUL byte", "check how the path was written")
    target = target.resolve()
    if not target.exists():
        raise _error(("path",), f"FMU file '{ref}' not found",
                     f"paths are relative to the diagram's file (looked for {target})")
    if not target.is_file():
        raise _error(("path",), f"'{ref}' is not a file", "give the path of an .fmu file")
    if not zipfile.is_zipfile(target):
        raise _error(("path",), f"'{ref}' is not an FMU: it is not a zip archive",
                     "an FMU is a zip archive with a modelDescription.xml, e.g. made by 'blockrun export fmu'")
    with zipfile.ZipFile(target) as z:
        if "modelDescription.xml" not in z.namelist():
            raise _error(("path",), f"'{ref}' is not an FMU: the archive has no modelDescription.xml",
                         "an FMU is a zip archive with a modelDescription.xml, e.g. made by 'blockrun export fmu'")
    return target


def _value(raw: Any, info: ValidationInfo, loc: tuple) -> np.ndarray:
    """A params value (a number, an expression of the diagram's params, or a list of them)."""
    scope = (info.context or {}).get("scope")
    if isinstance(raw, list):
        return np.array([float(_value(v, info, loc)) for v in raw])
    if isinstance(raw, bool) or not isinstance(raw, (int, float, str)):
        raise _error(loc, f"expected a number, an expression or a list of them, got {type(raw).__name__}")
    if isinstance(raw, str):
        try:
            parsed = _expr.parse(raw)
            value = scope.expression_value(raw) if scope is not None else _expr.evaluate(parsed, {})
        except _expr.ExprError as exc:
            raise _error(loc, exc.message, exc.hint) from None
        raw = np.asarray(value)
        if raw.dtype.kind not in "fi":
            raise _error(loc, "expected a number")
    value = np.asarray(raw, dtype=float)
    if np.isnan(value).any():
        raise _error(loc, "expected a number, got NaN")
    return value


class _FmuParams(ParamsModel):
    path: str = Field(..., description="the .fmu file (FMI 2.0 co-simulation), relative to this diagram's file")
    params: dict[str, Any] = Field(default_factory=dict,
                                   description="FMU parameters set before initialisation: name -> number or "
                                               "expression of the diagram's params (a list for a vector "
                                               "name[1] ... name[n])")
    sample_time: SampleTime = Field(
        INHERIT, description="the communication step (a whole multiple of dt), or -1 for the diagram's step dt [s]")
    # Filled in by the validator from the file and the diagram's params; not written by users.
    fmu_file: SkipJsonSchema[str] = Field("", exclude=True)
    param_values: SkipJsonSchema[Vector] = Field(default_factory=list, exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _read_fmu(cls, data: Any, info: ValidationInfo) -> Any:
        if not isinstance(data, dict):
            return data
        refuse_computed(cls, data, ("fmu_file", "param_values"), "the FMU file")
        ref, given = data.get("path"), data.get("params", {})
        if not isinstance(ref, str) or not ref.strip() or not isinstance(given, dict):
            return data  # refused with its place by the field types
        target = _find(ref, info)
        try:
            fmu = describe(target)
        except FmuError as exc:
            raise _error(("path",), f"'{ref}': {exc.message}", exc.hint) from None
        except zipfile.BadZipFile as exc:
            raise _error(("path",), f"'{ref}' is not an FMU: {exc}") from None
        values = []
        for name, raw in given.items():
            var = fmu.params.get(name)
            if var is None:
                near = difflib.get_close_matches(str(name), list(fmu.params), n=1)
                raise _error(("params", name), f"the FMU has no settable parameter '{name}'",
                             f"did you mean '{near[0]}'?" if near else
                             f"its parameters: {', '.join(fmu.params) or 'none'}")
            value = _value(raw, info, ("params", name))
            if value.shape != var.shape:
                want = "a number" if var.shape == () else f"a list of {var.shape[0]} numbers"
                raise _error(("params", name), f"parameter '{name}' of the FMU takes {want}")
            values.extend(np.atleast_1d(value).tolist())
        return dict(data, fmu_file=str(target), param_values=values)


@register
class FMU(_Sampled):
    """A co-simulation FMU (FMI 2.0) run through FMPy: every ``sample_time`` (the communication
    step h, default the diagram's dt) it sets the FMU's inputs, calls ``fmi2DoStep(t, h)`` and
    holds the outputs until the next hit (zero-order hold).

    Ports are read from the FMU's modelDescription.xml: one input port per variable of
    causality input and one output port per variable of causality output, in the file's
    order, named after the variable (characters other than letters, digits and ``_``
    become ``_``: ``sticks.left_x`` is the port ``sticks_left_x``); the variables ``x[1]`` ...
    ``x[n]`` are one vector port ``x`` of n. Real variables are float ports, Integer and
    Enumeration int ports, Boolean bool ports; each port has the unit the FMU declares.

    Timing, as a co-simulation master: the outputs at a hit t_k are those after the step that
    ended at t_k, computed by the FMU from the inputs set at t_(k-1); at t = 0 they are the
    outputs after initialisation. So an input reaches an output one communication step later
    (no input has direct feedthrough, and a loop through an FMU block is legal). ``params``
    sets the FMU's parameters before initialisation. Interpreter and fused backend only:
    numba and C refuse it. Batch runs instantiate the FMU once per instance (docs/fmi.md).
    """

    family = "cosimulation"
    Params = _FmuParams
    example = {"path": "model.fmu", "params": {"k": 2.0}}
    not_traced = "calls the FMU's C functions through FMPy at every communication step"
    conformance_exempt = "needs an .fmu file: tests/fmi/test_fmu_block.py runs it on every backend"
    not_cached = "its plan holds a loaded FMU (a native library) and depends on the .fmu file, which the cache key does not cover"

    def __init__(self, params: _FmuParams) -> None:
        super().__init__(params)
        self.info = describe(params.fmu_file)
        self._in_ports = tuple(Port(v.port, dtype=v.dtype, shape=v.shape, feedthrough=False, unit=v.unit,
                                    description=v.description) for v in self.info.inputs)
        self._out_ports = tuple(Port(v.port, dtype=v.dtype, shape=v.shape, unit=v.unit, description=v.description)
                                for v in self.info.outputs)
        chosen = [self.info.params[name] for name in params.params]
        self._param_vars = Variables.of([r for v in chosen for r in v.refs])
        self._in_vars = Variables.of([r for v in self.info.inputs for r in v.refs])
        self._out_vars = Variables.of([r for v in self.info.outputs for r in v.refs])
        self._out_sizes = [len(v.refs) for v in self.info.outputs]

    def input_ports(self):
        return self._in_ports

    def output_ports(self):
        return self._out_ports

    def infer_shapes(self, in_shapes):
        return [p.shape for p in self._out_ports]

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)  # p.Ts: the communication step, one for the batch
        if n > 1 and self.info.only_once:
            raise ValueError(f"the FMU can be instantiated only once per process "
                             f"(canBeInstantiatedOnlyOncePerProcess), and a batch of {n} needs {n} instances")
        p.block_path = ""  # the engine's bind fills in the block's path (for messages at run time)
        try:
            p.fmu = FmuRuntime(self.info, self._param_vars, values.get("param_values", np.zeros((n, 0))), n, p.Ts,
                               self._in_vars, self._out_vars, sum(self._out_sizes))
        except FmuCallError as exc:
            raise param_error("params" if self.params.params else "path",
                              f"the FMU refused to start: {exc.message}",
                              "check the values in 'params' against the FMU's ranges (its log is quoted)") from None
        except ImportError:
            raise param_error("path", "FMPy is not installed", PIP_HINT) from None
        return p

    def dstate_shape(self, p):
        return (p.fmu.n_out + 1,)

    def initial_dstate(self, p):
        return p.fmu.initial

    def output(self, t, u, x, xd, p):
        outs, at = [], 0
        for port, size in zip(self._out_ports, self._out_sizes):
            cells = xd[:, at:at + size]
            at += size
            value = cells if port.shape else cells[:, 0]
            outs.append(value.astype({"float": np.float64, "int": np.int64, "bool": np.bool_}[port.dtype]))
        return outs[0] if len(outs) == 1 else tuple(outs)  # () for an FMU without outputs

    def update(self, t, u, x, xd, p):
        n = p.batch_size
        cells = np.concatenate([np.asarray(v, dtype=float).reshape(n, -1) for v in u], axis=1) if u else \
            np.zeros((n, 0))
        try:
            return p.fmu.step(t, cells, np.asarray(xd, dtype=float))
        except FmuCallError as exc:
            row = f" (batch instance {exc.row})" if n > 1 else ""
            raise SimulationFault(f"FMU '{self.info.file.name}'{row}: {exc.message}", block=p.block_path,
                                  port="", t=t, step=int(round(t / p.base_dt)),
                                  hint="the FMU's own message is quoted; what was recorded up to here is kept") \
                from None
