"""Where a new section goes in a diagram file, and its text (a flow mapping or block lines)."""
from __future__ import annotations

from typing import Any

from ...format.diagram import TOP_KEYS
from . import yamltext as yt


def nested_flow(keys: tuple[str, ...], value_text: str) -> str:
    for key in reversed(keys):
        value_text = "{" + f"{key}: {value_text}" + "}"
    return value_text


def section_text(text: str, mapping: Any, keys: tuple[str, ...], value_text: str, flow: bool) -> str:
    """A new top-level section holding `keys` -> value: `{k: v}` if `flow` or the level is a flow
    mapping, else the block lines below it."""
    inner = nested_flow(keys[1:], value_text)
    if flow or mapping.flow_style:
        return "{" + f"{keys[0]}: {inner}" + "}"
    indent = yt.column(text, yt.start(mapping.value[0][0])) + 2
    return yt.newline_of(text) + " " * indent + f"{keys[0]}: {inner}"


def next_top_key(mapping: Any, key: str) -> str | None:
    """The first key after `key` in TOP_KEYS order that the mapping has (insert before it)."""
    present = {k.value for k, _ in mapping.value}
    later = TOP_KEYS[TOP_KEYS.index(key) + 1:] if key in TOP_KEYS else ()
    return next((k for k in later if k in present), None)
