"""JSON Schema of the diagram format, generated from the block params models.

One branch per block type (selected by its ``type`` constant) so an editor such as
VS Code (with the YAML extension) completes each block's parameters.
"""
from __future__ import annotations

from typing import Any

from ..base import names
from ..model import registry
from ..model.solvers import SOLVER_NAMES as SOLVERS

_IDENT = names.schema_pattern(names.IDENTIFIER)[1:-1]  # without ^ and $
_REF = {"type": "string", "pattern": rf"^{_IDENT}(\.{_IDENT})*$",
        "description": "signal reference: 'block', 'block.port' or 'sub.block.port'"}
_RECORD_ENTRY = {"anyOf": [_REF, {
    "type": "object", "required": ["signal"], "additionalProperties": False,
    "properties": {"signal": _REF, "unit": {"type": "string", "maxLength": 40,
                                             "description": "the column's unit, e.g. m, rad/s or -"}}}]}
_NUM = {"anyOf": [{"type": "number"}, {"type": "string", "description": "expression"}]}


# The optional 'plots' section (docs/plots.md).
_COLUMN = {"type": "string", "minLength": 1,
           "description": "a 'record' column name, or 'column[i]' for one element of a vector column"}
_COLUMNS = {"anyOf": [_COLUMN, {"type": "array", "items": _COLUMN, "minItems": 1}]}
_UNIT = {"type": "string", "minLength": 1,
         "description": "axis unit: 'deg' draws radians in degrees, 'rpm' rad/s in rev/min; '-' for none"}
_PANEL = {"type": "object", "additionalProperties": False, "required": ["signals", "unit"],
          "properties": {"signals": _COLUMNS, "commanded": _COLUMNS,
                         "label": {"type": "string", "minLength": 1}, "unit": _UNIT}}
_TITLE = {"type": "string", "description": "figure title (default: its name)"}
_TIME_PLOT = {"type": "object", "title": "time plot", "additionalProperties": False, "required": ["panels"],
              "properties": {"kind": {"const": "time"}, "title": _TITLE,
                             "panels": {"type": "array", "minItems": 1, "items": _PANEL,
                                        "description": "stacked panels sharing the time axis"}}}
_XY_PLOT = {"type": "object", "title": "xy plot", "additionalProperties": False,
            "required": ["kind", "x", "y", "unit"],
            "properties": {"kind": {"const": "xy"}, "title": _TITLE, "x": _COLUMN, "y": _COLUMN, "unit": _UNIT}}
_XYZ_PLOT = {"type": "object", "title": "xyz plot", "additionalProperties": False,
             "required": ["kind", "x", "y", "z", "unit"],
             "properties": {"kind": {"const": "xyz"}, "title": _TITLE, "x": _COLUMN, "y": _COLUMN,
                            "z": _COLUMN, "unit": _UNIT}}
PLOTS = {"type": "object", "description": "figures drawn by --plot and 'blockrun plot' (docs/plots.md)",
         "propertyNames": {"pattern": names.schema_pattern(names.FILE_NAME)},
         "additionalProperties": {"oneOf": [_TIME_PLOT, _XY_PLOT, _XYZ_PLOT]}}


# The optional 'layout' section: the editor's block positions (docs/format.md#layout).
LAYOUT = {"type": "object", "description": "where the editor draws each block: BLOCK: [x, y] in canvas units "
                                           "(x to the right, y down); ignored by simulation",
          "propertyNames": {"pattern": names.schema_pattern(names.IDENTIFIER)},
          "additionalProperties": {"type": "array", "minItems": 2, "maxItems": 2, "items": {"type": "number"}}}


def _hoist(schema: dict, defs: dict) -> dict:
    for name, sub in schema.pop("$defs", {}).items():
        defs[name] = sub
    return schema


def diagram_schema() -> dict[str, Any]:
    defs: dict[str, Any] = {}
    branches = []
    for name, cls in registry.all_types().items():
        ps = _hoist(cls.Params.model_json_schema(ref_template="#/$defs/{model}"), defs)
        props = {"type": {"const": name, "description": cls.summary()}}
        for key, sub in ps.get("properties", {}).items():
            sub = dict(sub)
            sub.pop("title", None)
            props[key] = sub
        props["inputs"] = {
            "description": "input signals: a list in port order, or a mapping port: signal",
            "anyOf": [{"type": "array", "items": _REF}, {"type": "object", "additionalProperties": _REF},
                      _REF]}
        branch = {"type": "object", "title": name, "description": cls.summary(),
                  "properties": props, "required": ["type"] + list(ps.get("required", [])),
                  "additionalProperties": False}
        branches.append({"if": {"properties": {"type": {"const": name}}, "required": ["type"]},
                         "then": branch})
    type_names = list(registry.all_types())
    block = {"type": "object", "required": ["type"],
             "properties": {"type": {"enum": type_names, "description": "block type"}},
             "allOf": branches}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://blockrun.dev/schema/diagram-1.json",
        "title": "blockrun diagram (format version 1)",
        "type": "object",
        "required": ["blockrun", "blocks"],
        "additionalProperties": False,
        "properties": {
            "blockrun": {"const": 1, "description": "format version"},
            "name": {"type": "string", "pattern": names.schema_pattern(names.FILE_NAME)},
            "description": {"type": "string"},
            "params": {"type": "object", "description": "named values; strings are expressions",
                       "propertyNames": {"pattern": r"^[A-Za-z][A-Za-z0-9_]*$"},
                       "additionalProperties": {"anyOf": [_NUM, {"type": "array"}]}},
            "simulation": {"type": "object", "additionalProperties": False,
                           "properties": {"t_end": _NUM, "dt": _NUM,
                                          "solver": {"enum": list(SOLVERS)}}},
            "blocks": {"type": "object", "minProperties": 1,
                       "propertyNames": {"pattern": names.schema_pattern(names.IDENTIFIER)},
                       "additionalProperties": {"$ref": "#/$defs/block"}},
            "record": {"anyOf": [{"type": "object", "additionalProperties": _RECORD_ENTRY,
                                  "propertyNames": {"pattern": names.schema_pattern(names.COLUMN),
                                                    "not": {"const": "time"}}},
                                 {"type": "array", "items": _RECORD_ENTRY}]},
            "plots": PLOTS,
            "metrics": {"type": "object", "description": "one number per run from the recorded signals, "
                                                         "e.g. 'overshoot: max(z) - 1' (docs/format.md)",
                        "propertyNames": {"pattern": names.schema_pattern(names.COLUMN)},
                        "additionalProperties": {"type": ["string", "number"]}},
            "layout": LAYOUT,
        },
        "$defs": dict(defs, block=block),
    }
