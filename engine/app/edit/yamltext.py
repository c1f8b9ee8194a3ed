"""Editing YAML text in place: values written as text, and splices at the parser's node marks.

Every function here takes the source text and PyYAML nodes composed from it (their marks
give character offsets) and returns new text in which only the edited span differs; the
caller composes the new text again before the next edit. Nothing is re-serialised, so
comments, key order, quoting, flow or block style and alignment outside the edit stay
byte for byte as they were (docs/editor.md).
"""
from __future__ import annotations

import json
import math
import re
from typing import Any

import yaml

from ...base.errors import DiagramError
from ...format.yamlcore import YAML11_BOOLS
from ...format.yamlio import parse_yaml

Node = yaml.Node


# -- values as YAML text ------------------------------------------------------------------------

def _reads_as(text: str) -> Any:
    """What blockrun's YAML 1.2 loader reads `text` as, both as a flow and as a block value
    (the sentinel `_UNREADABLE` if it refuses either or they differ)."""
    try:
        flow = parse_yaml("{k: " + text + "}")
        block = parse_yaml("k: " + text + "\n")
    except DiagramError:
        return _UNREADABLE
    if not isinstance(flow, dict) or not isinstance(block, dict) or flow.get("k", _UNREADABLE) != block.get("k"):
        return _UNREADABLE
    return flow["k"]


_UNREADABLE = object()


def _same(read: Any, value: Any) -> bool:
    """`read` (what the text reads back as) is `value`, types included (1 is not 1.0 or true)."""
    if isinstance(value, list):
        return isinstance(read, list) and len(read) == len(value) and all(map(_same, read, value))
    if isinstance(value, dict):
        return (isinstance(read, dict) and list(read) == list(value)
                and all(_same(read[k], value[k]) for k in value))
    if isinstance(value, float) and isinstance(read, float) and math.isnan(value):
        return math.isnan(read)
    return type(read) is type(value) and read == value


def quoted(text: str, style: str = '"') -> str:
    """`text` as a quoted YAML scalar: single quotes when `style` is "'", else double quotes
    (JSON's escapes are YAML 1.2's)."""
    if style == "'" and text.isprintable():
        return "'" + text.replace("'", "''") + "'"
    return "".join(c if _yaml_printable(c) else f"\\u{ord(c):04x}" for c in json.dumps(text, ensure_ascii=False))


def _yaml_printable(c: str) -> bool:
    """A character written as it is inside double quotes: YAML's printable characters (1.2,
    5.1), less those PyYAML takes for line breaks (U+0085, U+2028, U+2029), which a quoted
    scalar would fold into a space."""
    o = ord(c)
    return (c in "\t\n\r" or 0x20 <= o <= 0x7E or (0xA0 <= o <= 0xD7FF and o not in (0x2028, 0x2029))
            or 0xE000 <= o <= 0xFFFD or o >= 0x10000)


def number_text(value: int | float) -> str:
    """An int or float as YAML 1.2 reads it back exactly (repr; .inf, -.inf, .nan)."""
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
    return repr(value)


def scalar_text(value: Any, style: str = "") -> str:
    """`value` (None, bool, int, float or str) as a YAML scalar that reads back as `value`.

    A string is written plain when it reads back as that same string (and is not a word YAML
    1.1 reads as a boolean), else quoted; `style` '"' or "'" keeps the quotes of the value it
    replaces."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return number_text(value)
    if not isinstance(value, str):
        raise TypeError(f"not a scalar: {value!r}")
    if style in ('"', "'"):
        return quoted(value, style)
    plain = value == value.strip() and value != "" and "\n" not in value and value not in YAML11_BOOLS
    if plain and _same(_reads_as(value), value):
        return value
    return quoted(value)


def flow_text(value: Any, style: str = "") -> str:
    """`value` (a scalar, list or mapping) as one line of flow YAML that reads back as `value`."""
    if isinstance(value, list):
        return "[" + ", ".join(flow_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{scalar_text(str(k))}: {flow_text(v)}" for k, v in value.items()) + "}"
    return scalar_text(value, style)


def same_value(old_text: str, new_text: str) -> bool:
    """Whether two spellings of a flow value read as the same value (1.9851e-4 and 0.00019851
    do; 2 and 2.0 do not): a value set to what it is keeps its text."""
    old = _reads_as(old_text)
    return old is not _UNREADABLE and _same(_reads_as(new_text), old)


def check_reads_back(text: str, value: Any) -> None:
    """Refuse (an internal error: a bug here, not the user's) text that would not read back as `value`."""
    if not _same(_reads_as(text), value):
        raise ValueError(f"internal error: {text!r} would not read back as {value!r}")


# -- positions ----------------------------------------------------------------------------------

def start(node: Node) -> int:
    return node.start_mark.index


def end(text: str, node: Node) -> int:
    """Where `node`'s own text ends: after its last character, not after the comments and blank
    lines that PyYAML counts into a block collection or a block scalar."""
    if isinstance(node, yaml.MappingNode) and not node.flow_style and node.value:
        return end(text, node.value[-1][1])
    if isinstance(node, yaml.SequenceNode) and not node.flow_style and node.value:
        return end(text, node.value[-1])
    stop = node.end_mark.index
    if isinstance(node, yaml.ScalarNode) and node.style in ("|", ">"):
        while stop > node.start_mark.index and text[stop - 1] in " \n\r":
            stop -= 1
    return stop


def is_block(node: Node) -> bool:
    """A block mapping or sequence (one entry per line), or a block scalar (| or >)."""
    if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)):
        return not node.flow_style and bool(node.value)
    return isinstance(node, yaml.ScalarNode) and node.style in ("|", ">")


def line_start(text: str, at: int) -> int:
    return text.rfind("\n", 0, at) + 1


def next_line(text: str, at: int) -> int:
    """The start of the line after the one holding offset `at` (len(text) at the last line)."""
    nl = text.find("\n", at)
    return len(text) if nl < 0 else nl + 1


def column(text: str, at: int) -> int:
    return at - line_start(text, at)


def splice(text: str, a: int, b: int, new: str) -> str:
    return text[:a] + new + text[b:]


_ALIGNED_COMMENT = re.compile(r"( {2,})#")


def splice_aligned(text: str, a: int, b: int, new: str) -> str:
    """`splice`, keeping a comment after the span on the same line in its column: the spaces
    before it (two or more: it was aligned) shrink or grow by what the line grew or shrank,
    leaving at least two. Nothing is moved when a quote stands between the span and the '#', or
    when the span or its new text holds a line end (whole lines put in or taken out)."""
    stop = text.find("\n", b)
    stop = len(text) if stop < 0 else stop
    found = _ALIGNED_COMMENT.search(text, b, stop)
    grow = len(new) - (b - a)
    if "\n" in new or "\n" in text[a:b] or found is None or grow == 0 or any(q in text[b:found.start()] for q in "'\""):
        return splice(text, a, b, new)
    pad = len(found.group(1))
    keep = max(pad - grow, 2)
    text = text[:found.start()] + " " * keep + text[found.end(1):]
    return splice(text, a, b, new)


def newline_of(text: str) -> str:
    """The file's line ending ('\\r\\n' if its first line ends so)."""
    nl = text.find("\n")
    return "\r\n" if nl > 0 and text[nl - 1] == "\r" else "\n"


# -- mappings -----------------------------------------------------------------------------------

def entry(mapping: Node, key: str) -> tuple[Node, Node] | None:
    """The (key node, value node) of `key` in a mapping node, or None."""
    for knode, vnode in mapping.value:
        if isinstance(knode, yaml.ScalarNode) and knode.value == key:
            return knode, vnode
    return None


def replace_value(text: str, knode: Node, vnode: Node, value_text: str) -> str:
    """`vnode` (the value of `knode`) replaced by one-line `value_text`. A block value (lines
    below its key) is replaced from the key's colon on, with the comments inside it."""
    if is_block(vnode):
        colon = text.index(":", knode.end_mark.index)
        return splice(text, colon + 1, end(text, vnode), " " + value_text)
    a, b = start(vnode), end(text, vnode)
    if a == b and text[a - 1:a] == ":":  # an empty value, 'key:'
        value_text = " " + value_text
    return splice_aligned(text, a, b, value_text)


def lead_start(text: str, at: int) -> int:
    """The start of the line holding offset `at`, moved up over the comment lines right above it
    (with no blank line between): a comment on its own line belongs to the entry below it, so
    what is put before that entry goes above its comment."""
    begin = line_start(text, at)
    while begin > 0:
        above = line_start(text, begin - 1)
        if not text[above:begin].strip().startswith("#"):
            break
        begin = above
    return begin


def _block_indent(text: str, mapping: Node) -> int:
    return column(text, start(mapping.value[0][0]))


def insert_entry(text: str, mapping: Node, key_text: str, value_text: str, before: str | None = None,
                 parent_indent: int = 0) -> str:
    """`key_text: value_text` added to a mapping node: before the key `before` if the mapping has
    it, else at its end. In a block mapping the entry is a line of its own (`value_text` may be
    several lines, already indented for it; it then starts with a newline)."""
    nl = newline_of(text)
    found = entry(mapping, before) if before else None
    if mapping.flow_style or not mapping.value:
        pair = f"{key_text}: {value_text}"
        if not mapping.value:  # '{}', or an empty value 'key:' (a null scalar is not a mapping)
            return splice(text, start(mapping), mapping.end_mark.index, "{" + pair + "}")
        if found is not None:
            return splice(text, start(found[0]), start(found[0]), pair + ", ")
        at = end(text, mapping.value[-1][1])
        return splice(text, at, at, ", " + pair)
    indent = " " * _block_indent(text, mapping)
    sep = "" if value_text.startswith(nl) else " "
    line = f"{indent}{key_text}:{sep}{value_text}{nl}"
    if found is not None:
        at = lead_start(text, start(found[0]))
        return splice(text, at, at, line)
    at = next_line(text, end(text, mapping.value[-1][1]))
    if at == len(text) and not text.endswith("\n"):
        line = nl + line
    return splice(text, at, at, line)


def remove_entry(text: str, mapping: Node, key: str) -> str:
    """The entry `key` taken out of a mapping node (in a block mapping: its lines)."""
    pairs = mapping.value
    i = next(i for i, (k, _) in enumerate(pairs) if k.value == key)
    knode, vnode = pairs[i]
    if mapping.flow_style:
        if i + 1 < len(pairs):
            return splice(text, start(knode), start(pairs[i + 1][0]), "")
        if i > 0:
            return splice(text, end(text, pairs[i - 1][1]), end(text, vnode), "")
        return splice(text, start(knode), end(text, vnode), "")
    return splice(text, line_start(text, start(knode)), next_line(text, end(text, vnode)), "")


def renamed_key(text: str, knode: Node, new: str) -> tuple[int, int, str]:
    """The span and text that rename the key `knode` to `new`. Where the value after it was
    aligned to a column (more than one space after the colon) it stays in that column if it can."""
    a, b = start(knode), knode.end_mark.index
    new_text = scalar_text(new, knode.style or "")
    if text[b:b + 1] == ":":
        pad = len(text[b + 1:]) - len(text[b + 1:].lstrip(" "))
        if pad > 1 and text[b + 1 + pad:b + 2 + pad] not in ("", "\n", "\r", "#"):
            keep = max(pad + (b - a) - len(new_text), 1)
            return a, b + 1 + pad, new_text + ":" + " " * keep
    return a, b, new_text


# -- sequences ----------------------------------------------------------------------------------

def append_item(text: str, seq: Node, item_text: str) -> str:
    """`item_text` added at the end of a sequence node."""
    if seq.flow_style or not seq.value:
        if not seq.value:
            return splice(text, start(seq), seq.end_mark.index, "[" + item_text + "]")
        at = end(text, seq.value[-1])
        return splice(text, at, at, ", " + item_text)
    first = start(seq.value[0])
    dash = text.rfind("-", 0, first)
    at = next_line(text, end(text, seq.value[-1]))
    line = " " * column(text, dash) + "- " + item_text + newline_of(text)
    if at == len(text) and not text.endswith("\n"):
        line = newline_of(text) + line
    return splice(text, at, at, line)


def insert_item(text: str, seq: Node, i: int, item_text: str) -> str:
    """`item_text` put into a sequence node before its item `i` (at its end when i is its
    length); in a block sequence a line of its own, above the comment lines of item `i`."""
    if i >= len(seq.value):
        return append_item(text, seq, item_text)
    at = start(seq.value[i])
    if seq.flow_style:
        return splice(text, at, at, item_text + ", ")
    dash = text.rfind("-", 0, at)
    line = lead_start(text, dash)
    return splice(text, line, line, " " * column(text, dash) + "- " + item_text + newline_of(text))


def remove_item(text: str, seq: Node, i: int) -> str:
    """Item `i` taken out of a sequence node."""
    items = seq.value
    if seq.flow_style:
        if i + 1 < len(items):
            return splice(text, start(items[i]), start(items[i + 1]), "")
        if i > 0:
            return splice(text, end(text, items[i - 1]), end(text, items[i]), "")
        return splice(text, start(items[i]), end(text, items[i]), "")
    dash = text.rfind("-", 0, start(items[i]))
    return splice(text, line_start(text, dash), next_line(text, end(text, items[i])), "")


# -- several edits at once ----------------------------------------------------------------------

Span = tuple[int, int, str]


def splice_all(text: str, spans: list[Span]) -> str:
    """Apply non-overlapping replacements (a, b, new), last first, so earlier offsets stay valid."""
    stop = len(text) + 1
    for a, b, new in sorted(set(spans), key=lambda s: s[0], reverse=True):
        if b > stop:
            raise ValueError("internal error: overlapping edits")
        text = splice_aligned(text, a, b, new)
        stop = a
    return text
