"""How a plain YAML scalar is read: the YAML 1.2 core schema, and the forms YAML 1.1 reads otherwise.

PyYAML implements YAML 1.1; `CoreLoader` (and `FastCoreLoader`, the same on libyaml's parser)
types plain scalars by the YAML 1.2 core schema instead. A plain form that YAML 1.1 and 1.2
readers take for different values (012, 0o17, 1_000, +0x1F, a date, ``<<``) is refused with a
located message (`refuse_yaml11`); a plain word YAML 1.1 reads as a boolean (yes, off) is a
warning. `scalar_value` gives a scalar node's value. docs/format.md has the table, form by form.
"""
from __future__ import annotations

import re
from typing import Any

import yaml

from ..base.errors import DiagramError, DiagramWarning, Location

CORE = "tag:yaml.org,2002:"
ALLOWED_SCALAR_TAGS = {CORE + t for t in ("str", "int", "float", "bool", "null")}


class CoreLoader(yaml.SafeLoader):
    """SafeLoader with the YAML 1.2 core schema's resolvers (see `_RESOLVERS`)."""


# How a plain (unquoted) scalar is typed: the YAML 1.2 core schema
# (https://yaml.org/spec/1.2.2/#1032-tag-resolution), first match wins. PyYAML implements
# YAML 1.1, which reads some plain values differently (012 is octal 10, 1:30 is 90, yes/on are
# true, 1_000 is 1000): a form that YAML 1.1 and 1.2 readers take for different values is
# refused with a located message (tag _YAML11_NUMBER) rather than read one way here and
# another way by other tools. docs/format.md has the table, form by form.
_YAML11_NUMBER = "tag:blockrun,2025:yaml11-number"  # private: never written by a user
_DIGITS_AND_SIGNS = list("-+0123456789")
_PYYAML_RX = {tag: rx for resolvers in yaml.SafeLoader.yaml_implicit_resolvers.values() for tag, rx in resolvers}
_RESOLVERS: list[tuple[str, Any, list[str]]] = [  # tag, regex (text or compiled), first characters
    (CORE + "null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    (CORE + "bool", r"^(?:true|True|TRUE|false|False|FALSE)$", list("tTfF")),
    (CORE + "int", r"^(?:[-+]?(?:0|[1-9][0-9]*)|0x[0-9a-fA-F]+)$", _DIGITS_AND_SIGNS),
    # (YAML 1.2's float also matches plain digits, which the int rule above has taken: here a
    # dot or an exponent is required, so that 012 falls through to the refusal below)
    (CORE + "float", r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+\.[0-9]*)(?:[eE][-+]?[0-9]+)?|[-+]?[0-9]+[eE][-+]?[0-9]+
                          |[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$""", _DIGITS_AND_SIGNS + ["."]),
    # numbers only YAML 1.1 reads (or reads differently): binary, octal, a signed or
    # '_'-separated hexadecimal, and digits that the rules above did not take (a leading zero,
    # '_' separators). Base-60 forms (1:30) are not here: YAML 1.2 reads them as text, and text
    # is not a number (the expression says so). Each run of digits is matched as (?=(X))\N, which
    # never backtracks into X: a megabyte of digits fails in milliseconds, not seconds.
    (_YAML11_NUMBER, r"""^[-+]?(?:0b(?=([0-1_]+))\1|0o(?=([0-7_]+))\2|0x(?=([0-9a-fA-F_]+))\3
                              |(?:[0-9](?=([0-9_]*))\4(?:\.(?=([0-9_]*))\5)?|\.[0-9](?=([0-9_]*))\6)
                               (?:[eE][-+]?[0-9]+)?)$""",
     _DIGITS_AND_SIGNS + ["."]),
    # YAML 1.1's dates would be text in YAML 1.2, and text in a number's place is an expression
    # (2001-12-14 is 1975): refused (see `refuse_yaml11`), quoting makes it text.
    (CORE + "timestamp", _PYYAML_RX[CORE + "timestamp"], list("0123456789")),
    # '<<' would merge mappings in YAML 1.1: refused, never silently a plain key
    (CORE + "merge", _PYYAML_RX[CORE + "merge"], ["<"]),
]
CoreLoader.yaml_implicit_resolvers = {}
for _tag, _rx, _first in _RESOLVERS:
    CoreLoader.add_implicit_resolver(_tag, re.compile(_rx, re.X) if isinstance(_rx, str) else _rx, _first)

#: plain words YAML 1.1 readers (PyYAML's default, libyaml-based tools, many editors) take for
#: booleans and blockrun (YAML 1.2) reads as text: a warning where a file uses one. y/Y/n/N are
#: left out on purpose: the YAML 1.1 spec lists them, but PyYAML, libyaml and SnakeYAML read
#: them as text, and x/y/z are the natural names of coordinates (docs/format.md).
YAML11_BOOLS = frozenset(f(w) for w in ("yes", "no", "on", "off") for f in (str.lower, str.title, str.upper))


#: libyaml-backed twin of CoreLoader (None when PyYAML was built without libyaml)
FastCoreLoader: Any = None
if getattr(yaml, "__with_libyaml__", False):
    class FastCoreLoader(yaml.CSafeLoader):  # type: ignore[no-redef]
        """CoreLoader's YAML 1.2 resolvers on libyaml's parser."""
    FastCoreLoader.yaml_implicit_resolvers = CoreLoader.yaml_implicit_resolvers


STR, INT, FLOAT = CORE + "str", CORE + "int", CORE + "float"
#: Plain integers longer than this are refused: 10**309 is already beyond a float.
MAX_INT_DIGITS = 310
_PLAIN_INT = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")
PLAIN_FLOAT = re.compile(r"^[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)(?:[eE][-+]?[0-9]+)?$")


def mark_loc(mark: Any, file: str) -> Location:
    """The Location (1-based line and column) of a PyYAML mark in `file`."""
    return Location(file, mark.line + 1, mark.column + 1)


def _bool_word_warning(word: str, loc: Location) -> DiagramWarning:
    meaning = "true" if word.lower() in ("yes", "on") else "false"
    return DiagramWarning(f"'{word}' is read as the text '{word}', but YAML 1.1 readers (PyYAML, many "
                          f"editors and tools) read it as the boolean {meaning}", loc,
                          hint=f"rename it, or quote it ('{word}') so that every YAML reader agrees")


def _shown(text: str, limit: int = 40) -> str:
    """`text` for a message: at most `limit` characters."""
    return text if len(text) <= limit else text[:limit] + "..."


def _yaml11_reading(text: str) -> str:
    """What a YAML 1.1 reader (PyYAML's SafeLoader) makes of the plain scalar `text`, for a message."""
    if len(text) > 100:  # PyYAML's pure-Python parser would take seconds on a megabyte of digits
        return "a number"
    try:
        value = yaml.load(text, Loader=yaml.SafeLoader)
    except (yaml.YAMLError, ValueError):  # e.g. more digits than Python converts
        return "a number"
    return _number_text(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else "text"


def _number_text(value: int | float) -> str:
    """repr(value), shortened; "a number" for an int too long for Python to print."""
    try:
        return _shown(repr(value))
    except ValueError:
        return "a number"


def refuse_yaml11(node: yaml.ScalarNode, file: str) -> None:
    """Raise the located refusal of a plain scalar that YAML 1.1 and YAML 1.2 readers take for
    different values (a number form only one of them has, a date, '<<'); return for other tags."""
    text, loc = node.value, mark_loc(node.start_mark, file)
    if node.tag == CORE + "merge":
        raise DiagramError("YAML merge keys ('<<') are not supported", loc,
                           hint="write the keys out, or use params for shared values")
    if node.tag == CORE + "timestamp":
        raise DiagramError(f"{_shown(text)} looks like a date: YAML 1.1 reads it as a timestamp, YAML 1.2 "
                           "as text", loc, hint=f"quote it ('{_shown(text)}') if you mean text")
    if node.tag != _YAML11_NUMBER:
        return
    old, new = _yaml11_reading(text), "text"
    sign, digits = ("-" if text[0] == "-" else ""), text.lstrip("+-")
    shown = _shown(text)
    if digits[:2] in ("0b", "0o"):
        base, what = (2, "binary") if digits[1] == "b" else (8, "octal")
        try:
            value = _number_text(int(sign + digits[2:].replace("_", ""), base))
        except ValueError:  # not digits of that base
            value = "a number"
        if base == 8 and re.fullmatch(r"0o[0-7]+", text):
            new = value
        spelled = f" ({value})" if value != "a number" else ""
        raise DiagramError(f"{shown}: {what} numbers are not accepted ({_readings(old, new)})", loc,
                           hint=f"write it in decimal{spelled}, or quote it ('{shown}') if you mean text")
    if "_" in text:
        raise DiagramError(f"{shown}: '_' between digits is YAML 1.1 only ({_readings(old, new)})", loc,
                           hint=f"write {_shown(text.replace('_', ''))}, or quote it ('{shown}') if you mean text")
    if digits[:2] == "0x":
        raise DiagramError(f"{shown}: a sign before a hexadecimal number is YAML 1.1 only "
                           f"({_readings(old, new)})", loc,
                           hint="write it in decimal" + (f" ({old})" if old != "a number" else ""))
    decimal = _shown(sign + (digits.lstrip("0") or "0"))  # what YAML 1.2 reads: the digits in base 10
    raise DiagramError(f"{shown}: a number with a leading zero is not accepted ({_readings(old, decimal)})", loc,
                       hint=f"write {decimal} (YAML 1.1 reads a leading zero as octal), "
                            f"or quote it ('{shown}') if you mean text")


def _readings(old: str, new: str) -> str:
    """'YAML 1.1 reads it as OLD, YAML 1.2 as NEW', for a refusal."""
    if old == new:
        return f"YAML 1.1 and 1.2 read it as {old}"
    return f"YAML 1.1 reads it as {old}, YAML 1.2 as {new}"


def scalar_value(node: yaml.ScalarNode, loader: Any, file: str, warnings: list[DiagramWarning] | None) -> Any:
    """The value of a scalar node under the YAML 1.2 core schema, composed by `loader`; a plain
    word YAML 1.1 reads as a boolean appends a warning to `warnings` (when given). Plain
    decimal numbers and strings skip PyYAML's constructor machinery."""
    tag, text = node.tag, node.value
    if tag == STR:
        if text in YAML11_BOOLS and not node.style and warnings is not None:
            warnings.append(_bool_word_warning(text, mark_loc(node.start_mark, file)))
        return text
    if tag == INT and _PLAIN_INT.match(text):
        if len(text) > MAX_INT_DIGITS:  # Python refuses to convert over 4,300 digits, floats end at 1.8e308
            raise DiagramError(f"the number {_shown(text, 20)} has {len(text.lstrip('+-')):,} digits: "
                               f"it is beyond any value a parameter can hold (about 1.8e308)",
                               mark_loc(node.start_mark, file), hint="write it in scientific notation, e.g. 1e300")
        return int(text)
    if tag == FLOAT and PLAIN_FLOAT.match(text):
        return float(text)
    return loader.construct_object(node, deep=True)
