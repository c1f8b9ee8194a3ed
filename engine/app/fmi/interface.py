"""The FMI variables of a plan: what an exported FMU reads, writes and shows.

- **inputs**: each element of a host input, in the plan's layout order: a top-level
  ``Inport`` ``u`` (``u`` or ``u[1]`` .. ``u[n]``: FMI's 1-based element names) and the axes of
  a Joystick with ``source: input`` (``joystick.left_x`` ...);
- **outputs**: each element of the ``record`` columns, then of the top-level ``Outport`` blocks
  that are not recorded under the same name, with their units (a recorded Inport under its
  own name is its input variable; a name taken already gets ``record.`` or ``outport.`` before it);
- **parameters**: the diagram's top-level ``params`` (elements of a list param as
  ``name[1]`` ...), with the values they have in the exported code; those `tunable.find`
  found are settable before initialisation, those defined by an expression of others are
  calculated (FMI's ``calculatedParameter``), the others fixed at that value (the reason is
  in the variable's description).

Each variable says where the FMU finds it: ``("host", j)`` is ``HOST[j]``, ``("signal", j)``
is ``S[j]`` of the observed signals, ``("param", j)`` is the j-th parameter value.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


#: blockrun dtype -> FMI 2 type element
FMI_TYPE = {"float": "Real", "bool": "Boolean", "int": "Integer"}


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int                     # value reference
    fmi_type: str               # Real, Integer, Boolean
    causality: str              # input, output, parameter
    variability: str            # continuous, discrete, fixed
    where: tuple                # ("host" | "signal" | "param", index)
    start: float | None = None
    unit: str = ""
    description: str = ""


def _element_names(name: str, shape: tuple) -> list[str]:
    if not shape:
        return [name]
    return [f"{name}[{i + 1}]" for i in range(int(np.prod(shape)))]


def _variability(fmi_type: str, causality: str) -> str:
    if causality in ("parameter", "calculatedParameter"):
        return "fixed"
    return "continuous" if fmi_type == "Real" else "discrete"


def _param_text(name: str, params: Any) -> tuple[str, str]:
    """(causality, description) of top-level param `name` (`params`: `tunable.Parameters`)."""
    if name in params.tunable:
        return "parameter", f"diagram param {name} (settable before initialisation)"
    if name in params.calculated:
        return "calculatedParameter", f"diagram param {name} = {params.formulas.get(name, '')} (calculated)"
    why = params.fixed.get(name, "")
    return "parameter", f"diagram param {name} (fixed at its exported value{': ' + why if why else ''})"


def variables(plan: Any, host_slices: dict, sig_offsets: dict, params: Any = None) -> list[Variable]:
    """The FMU's variables, value references 1, 2, ... in this order: inputs, outputs, parameters
    (`params`: `tunable.Parameters`, which params the FMU takes at run time or calculates)."""
    from .tunable import Parameters
    params = params if params is not None else Parameters()
    out: list[Variable] = []
    taken: set[str] = set()

    def add(name: str, fmi_type: str, causality: str, where: tuple, start: Any = None, unit: str = "",
            description: str = "") -> None:
        taken.add(name)
        out.append(Variable(name, len(out) + 1, fmi_type, causality, _variability(fmi_type, causality), where,
                            start, unit, description))

    nodes = {nd.path: nd for nd in plan.nodes}
    for name, h in plan.inports.items():
        a, _ = host_slices[name]
        nd = nodes[name]
        fmi_type = FMI_TYPE[h.dtype]
        default = np.asarray(h.default).reshape(-1)
        if nd.type == "Joystick":
            from_block = [pt.name for pt in nd.block.output_ports()]
            names = [f"{name}.{axis}" for axis in from_block]
            what = f"axis of the Joystick {name} (host input), -1 .. 1"
        else:
            names = _element_names(name, h.shape)
            what = f"top-level Inport {name}"
        for j, elem in enumerate(names):
            add(elem, fmi_type, "input", ("host", a + j), default[j].item(), description=what)
    units = plan.record_units            # resolved at compile (engine/plan/units.py)
    inport_signals = {nd.outs[0]: nd.path for nd in plan.nodes if nd.path in plan.inports and nd.type == "Inport"}
    for col, sid in plan.record:
        if inport_signals.get(sid) == col:
            continue  # a recorded top-level Inport under its own name: the input variable is its value
        s = plan.signals[sid]
        a = sig_offsets[sid]
        label = col if col not in taken else f"record.{col}"
        for j, elem in enumerate(_element_names(label, s.shape)):
            add(elem, FMI_TYPE[s.dtype], "output", ("signal", a + j), unit=units.get(col, ""),
                description=f"recorded signal {s.name}")
    recorded = dict(plan.record)
    for name, sid in plan.outports.items():
        if recorded.get(name) == sid:
            continue
        s = plan.signals[sid]
        a = sig_offsets[sid]
        label = name if name not in taken else f"outport.{name}"
        for j, elem in enumerate(_element_names(label, s.shape)):
            add(elem, FMI_TYPE[s.dtype], "output", ("signal", a + j), unit=plan.signals[sid].unit,
                description=f"top-level Outport {name}")
    pos = 0
    for name, value in plan.params[0].items():
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
        shape = np.shape(value)
        causality, description = _param_text(name, params)
        for j, elem in enumerate(_element_names(name, shape)):
            start = float(arr[j]) if causality == "parameter" else None
            add(elem, "Real", causality, ("param", pos), start, description=description)
            pos += 1
    return out
