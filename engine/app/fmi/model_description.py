"""modelDescription.xml of an FMI 2.0 co-simulation FMU (FMI 2.0.4 standard, section 2.2)."""
from __future__ import annotations

import uuid
from typing import Any, Sequence
from xml.sax.saxutils import quoteattr

from .interface import Variable

#: the FMU's log categories (fmi2SetDebugLogging); errors are always logged
LOG_CATEGORIES = (("logStatusError", "errors: refused calls, bad values, non-finite state"),
                  ("logStatusWarning", "warnings"),
                  ("logEvents", "instantiation, initialisation, reset, termination"))


def guid(digest: bytes) -> str:
    """A GUID from a SHA-256 digest (its first 16 bytes, as a UUID in braces)."""
    return "{" + str(uuid.UUID(bytes=digest[:16])) + "}"


def _real(value: Any) -> str:
    return repr(float(value))


def _start(v: Variable) -> str:
    if v.start is None:
        return ""
    if v.fmi_type == "Boolean":
        return f' start="{"true" if v.start else "false"}"'
    if v.fmi_type == "Integer":
        return f' start="{int(v.start)}"'
    return f' start="{_real(v.start)}"'


def _scalar(v: Variable) -> str:
    attrs = (f"name={quoteattr(v.name)} valueReference=\"{v.vr}\" causality=\"{v.causality}\" "
             f"variability=\"{v.variability}\"")
    if v.causality == "output":
        attrs += ' initial="calculated"'
    elif v.causality == "parameter":
        attrs += ' initial="exact"'
    elif v.causality == "calculatedParameter":
        attrs += ' initial="calculated"'
    if v.description:
        attrs += f" description={quoteattr(v.description)}"
    unit = f" unit={quoteattr(v.unit)}" if v.unit and v.fmi_type == "Real" else ""
    return f"    <ScalarVariable {attrs}>\n      <{v.fmi_type}{_start(v)}{unit}/>\n    </ScalarVariable>"


def model_description(*, model_name: str, model_identifier: str, description: str, guid_text: str,
                      tool: str, date: str, t_end: float, dt: float, variables: Sequence[Variable],
                      sources: Sequence[str]) -> str:
    units = sorted({v.unit for v in variables if v.unit and v.fmi_type == "Real"})
    outputs = [i + 1 for i, v in enumerate(variables) if v.causality == "output"]
    initial = [i + 1 for i, v in enumerate(variables) if v.causality in ("output", "calculatedParameter")]
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(model_name)} guid="{guid_text}"'
             f' description={quoteattr(description)} generationTool={quoteattr(tool)}'
             f' generationDateAndTime="{date}" variableNamingConvention="structured"'
             f' numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier={quoteattr(model_identifier)}'
             ' canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"'
             ' canSerializeFMUstate="false" canInterpolateInputs="false" maxOutputDerivativeOrder="0">',
             '    <SourceFiles>', *(f"      <File name={quoteattr(s)}/>" for s in sources), '    </SourceFiles>',
             '  </CoSimulation>']
    if units:
        lines += ['  <UnitDefinitions>', *(f"    <Unit name={quoteattr(u)}/>" for u in units), '  </UnitDefinitions>']
    lines += ['  <LogCategories>',
              *(f"    <Category name={quoteattr(n)} description={quoteattr(d)}/>" for n, d in LOG_CATEGORIES),
              '  </LogCategories>',
              f'  <DefaultExperiment startTime="0.0" stopTime="{_real(t_end)}" stepSize="{_real(dt)}"/>',
              '  <ModelVariables>', *(_scalar(v) for v in variables), '  </ModelVariables>',
              '  <ModelStructure>']
    if outputs:
        lines += ['    <Outputs>', *(f'      <Unknown index="{i}"/>' for i in outputs), '    </Outputs>']
    if initial:  # FMI 2.0.4 section 2.2.8: the outputs and the calculated parameters
        lines += ['    <InitialUnknowns>', *(f'      <Unknown index="{i}"/>' for i in initial),
                  '    </InitialUnknowns>']
    lines += ['  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(lines)
