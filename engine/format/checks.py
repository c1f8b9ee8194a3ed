"""The shape checks every section of a diagram file goes through: a mapping where one is
expected, only known keys (with a "did you mean"), and how a value's kind is named in a message.
"""
from __future__ import annotations

import difflib
from typing import Any

from ..base.errors import DiagramError, Location
from .yamlio import LocDict


def near(word: str, options: Any) -> str:
    """"did you mean 'X'?" for the option closest to `word`, or "" when none is close."""
    found = difflib.get_close_matches(str(word), [str(o) for o in options], n=1)
    return f"did you mean '{found[0]}'?" if found else ""


def expect_mapping(value: Any, loc: Location, what: str, hint: str = "") -> LocDict:
    """`value` if it is a mapping, else a located error saying what it is instead."""
    if not isinstance(value, LocDict):
        raise DiagramError(f"{what} must be a mapping (key: value), not {kind_of(value)}", loc, hint=hint)
    return value


def kind_of(value: Any) -> str:
    """What a YAML value is, for a message: "a mapping", "a list", "empty", "a number", ..."""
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


def check_keys(d: LocDict, allowed: tuple, what: str) -> None:
    """A located error at the first key of `d` not in `allowed`, with the nearest allowed key."""
    for key in d:
        if key not in allowed:
            close = near(key, allowed)
            raise DiagramError(f"unknown key '{key}' in {what}", d.key_loc(key),
                               hint=close or "allowed keys: " + ", ".join(allowed))
