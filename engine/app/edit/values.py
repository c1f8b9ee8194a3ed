"""The values an operation writes: checked as `--set` checks them, and spelled as YAML text.

A value for a param, a simulation setting or a numeric block parameter is a number, an
expression string or a list of them (a string starting with '[' is a YAML flow list, as
for `--set NAME=[1, 2]`). An expression string that YAML reads as a number is written as
that number (``"3.0"`` gives ``k1_z: 3.0``); any other string is written plain when it reads
back as itself and quoted otherwise. Text parameters (``signs: "+-"``) take a string as it is.
"""
from __future__ import annotations

from typing import Any

from ...format.diagram import SOLVERS
from ...base.errors import DiagramError
from ...base.expr import ExprError, parse
from ...model.params import _EXPR_SCHEMA
from .workspace import a, OpError, located, near_hint
from .yamltext import _reads_as, check_reads_back, flow_text, scalar_text


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def expression_value(value: Any, what: str) -> Any:
    """A number, an expression string or a (nested) list of them, as `--set` accepts; a string
    '[...]' becomes the list it spells."""
    if _is_number(value):
        return value
    if isinstance(value, str):
        text = value.strip()
        if not text:
            raise OpError(f"{what}: the value is empty", hint="give a number or an expression, e.g. \"3.0\"")
        if text.startswith("["):
            from ..cmdline import parse_sets
            try:
                return expression_value(parse_sets([f"x={text}"])["x"], what)
            except DiagramError as exc:
                raise OpError(f"{what}: {exc.message.replace(repr('x=' + text), repr(text))}",
                              hint="write a list like [1, 2, deg(30)]") from None
        try:
            parse(text)
        except ExprError as exc:
            raise OpError(f"{what}: {text!r} is not an expression: {exc.message}", hint=exc.hint) from None
        return text
    if isinstance(value, list) and value:
        return [expression_value(v, what) for v in value]
    raise OpError(f"{what}: expected a number, an expression or a list of them, not {_json_kind(value)}",
                  hint="for example 3.0, \"2 * zeta * w\" or [1, 2]")


def _json_kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return "an empty list" if not value else "a list"
    if isinstance(value, str):
        return "a string"
    return "a number"


def expression_text(value: Any, style: str = "") -> str:
    """YAML text for a checked expression value (numbers spelled as given when given as text)."""
    if isinstance(value, list):
        return "[" + ", ".join(expression_text(v) for v in value) + "]"
    if isinstance(value, str) and _is_number(_reads_as(value)):
        return value  # "3.0" -> 3.0: the number the expression is
    text = scalar_text(value, style)
    if not (isinstance(value, str) and _is_number(_reads_as(value))):
        check_reads_back(text, value)
    return text


def field_kind(cls: type, name: str) -> str:
    """'text' for a parameter that takes a string as it is (a text or an enumeration), 'expr'
    for one that evaluates expressions (numbers, lists of them), 'data' for any other."""
    schema = cls.Params.model_json_schema().get("properties", {}).get(name, {})
    if schema.get("type") == "string":
        return "text"
    return "expr" if _accepts_expression(schema) else "data"


def _accepts_expression(schema: Any) -> bool:
    """Whether a field's JSON schema has the expression-string branch of params.py anywhere."""
    if isinstance(schema, dict):
        if schema.get("type") == "string" and schema.get("description") == _EXPR_SCHEMA["description"]:
            return True
        return any(_accepts_expression(v) for v in schema.values())
    if isinstance(schema, list):
        return any(_accepts_expression(v) for v in schema)
    return False


def block_param_text(cls: type, name: str, value: Any, what: str, style: str = "") -> str:
    """The YAML text of `value` for parameter `name` of a block of class `cls`, checked."""
    kind = field_kind(cls, name)
    if kind == "text":
        if not isinstance(value, str):
            raise OpError(f"{what}: {a(cls.type_name)} block's '{name}' is text, not {_json_kind(value)}",
                          hint=_enum_hint(cls, name) or f"give a string, e.g. \"{name}\"")
        enum = cls.Params.model_json_schema()["properties"][name].get("enum")
        if enum and value not in enum:
            raise OpError(f"{what}: {value!r} is not one of {', '.join(map(str, enum))}",
                          hint=near_hint(value, enum))
        text = scalar_text(value, style)
        check_reads_back(text, value)
        return text
    if kind == "expr":
        if isinstance(value, bool):
            return scalar_text(value)
        return expression_text(expression_value(value, what), style)
    if value is None or (isinstance(value, (list, dict)) and not value and kind != "data"):
        raise OpError(f"{what}: a value is needed")
    text = flow_text(value, style)
    check_reads_back(text, value)
    return text


def _enum_hint(cls: type, name: str) -> str:
    enum = cls.Params.model_json_schema()["properties"][name].get("enum")
    return f"one of: {', '.join(map(str, enum))}" if enum else ""


def simulation_text(key: str, value: Any, what: str, style: str = "") -> str:
    if key == "solver":
        if value not in SOLVERS:
            raise OpError(f"{what}: unknown solver {value!r}", hint=near_hint(value, SOLVERS, "solvers"))
        return scalar_text(value, style)
    return expression_text(expression_value(value, what), style)


def reference(value: Any, what: str) -> str:
    """A signal reference written in an op ('block', 'block.port', 'sub.block.port'), syntax checked."""
    from ...format.refs import is_ref
    if not isinstance(value, str) or not is_ref(value.strip()):
        raise OpError(f"{what} must be a signal reference like 'block' or 'block.port', not {value!r}",
                      hint="a reference names a block of the same level, optionally followed by '.port'")
    return value.strip()


def position(value: Any, what: str) -> int | float:
    import math
    if not _is_number(value) or not math.isfinite(value):
        raise OpError(f"'{what}' must be a finite number, not {value!r}", hint="canvas units, e.g. 120")
    return value


def reraise_load(exc: DiagramError) -> OpError:
    return OpError(f"the diagram as edited so far does not load: {located(exc)}", hint=exc.hint)
