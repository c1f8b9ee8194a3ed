"""A list set where a list is written, edited element by element (docs/editor.md, the operations).

The old and the new elements are matched by what they read as (difflib's longest matching
runs), so an element inserted or removed in the middle is a line of its own added or taken
out, and the elements after it keep their text and the comments on their lines; an element
that changed is replaced where it stands (a list inside the list edited the same way).
"""
from __future__ import annotations

import difflib
from typing import Any

import yaml

from ...format.yamlio import parse_yaml
from . import yamltext as yt
from .yamltext import Node, Span, column, end, line_start, newline_of, next_line, start


def compose_value(value_text: str) -> tuple[str, Node]:
    """The node tree of one flow value, composed by blockrun's YAML loader, with the text its
    marks index."""
    text = "k: " + value_text
    nodes: list[Any] = []
    parse_yaml(text, "<value>", require_mapping=True, inspect=lambda node, _: nodes.append(node))
    return text, nodes[0].value[0][1]


def _key(text: str, node: Node) -> str:
    """What an element reads as, for matching (its text, spaces collapsed, where it does not
    read on its own: a list written over lines)."""
    own = text[start(node):end(text, node)]
    read = yt._reads_as(own) if "\n" not in own else yt._UNREADABLE
    return " ".join(own.split()) if read is yt._UNREADABLE else repr((type(read).__name__, read))


def sequence_edits(text: str, old: Node, new_text: str, new: Node) -> list[Span]:
    """The spans that turn the sequence `old` (in `text`) into `new` (in `new_text`)."""
    olds, news = old.value, new.value
    new_of = lambda n: new_text[start(n):end(new_text, n)]  # noqa: E731
    matcher = difflib.SequenceMatcher(None, [_key(text, o) for o in olds], [_key(new_text, n) for n in news],
                                      autojunk=False)
    spans: list[Span] = []
    for tag, i1, i2, j1, j2 in matcher.get_opcodes():
        if tag == "equal":
            continue
        paired = min(i2 - i1, j2 - j1) if tag == "replace" else 0
        for o, n in zip(olds[i1:i1 + paired], news[j1:j1 + paired]):
            spans += _element_edits(text, o, new_text, n)
        if j2 - j1 > paired:
            spans.append(_insert(text, old, i1 + paired, [new_of(n) for n in news[j1 + paired:j2]]))
        if i2 - i1 > paired:
            spans.append(_remove(text, old, i1 + paired, i2))
    return spans


def _element_edits(text: str, o: Node, new_text: str, n: Node) -> list[Span]:
    if isinstance(o, yaml.SequenceNode) and isinstance(n, yaml.SequenceNode) and o.value and n.value:
        return sequence_edits(text, o, new_text, n)
    o_text, n_text = text[start(o):end(text, o)], new_text[start(n):end(new_text, n)]
    if isinstance(o, yaml.ScalarNode) and yt.same_value(o_text, n_text):
        return []
    return [(start(o), end(text, o), n_text)]


def _insert(text: str, seq: Node, i: int, added: list[str]) -> Span:
    """New elements put before element `i` of `seq` (after its last one when i is its length)."""
    items = seq.value
    if seq.flow_style:
        if i < len(items):
            at = start(items[i])
            return at, at, "".join(a + ", " for a in added)
        at = end(text, items[-1])
        return at, at, "".join(", " + a for a in added)
    nl = newline_of(text)
    dash = text.rfind("-", 0, start(items[min(i, len(items) - 1)]))
    lines = "".join(" " * column(text, dash) + "- " + a + nl for a in added)
    if i < len(items):
        at = yt.lead_start(text, dash)
        return at, at, lines
    at = next_line(text, end(text, items[-1]))
    if at == len(text) and not text.endswith("\n"):
        lines = nl + lines[:-len(nl)]
    return at, at, lines


def _remove(text: str, seq: Node, i1: int, i2: int) -> Span:
    """Elements i1 to i2 (not included) of `seq` taken out, with their lines in a block list."""
    items = seq.value
    if seq.flow_style:
        if i2 < len(items):
            return start(items[i1]), start(items[i2]), ""
        if i1 > 0:
            return end(text, items[i1 - 1]), end(text, items[i2 - 1]), ""
        return start(items[0]), end(text, items[-1]), ""
    dash = text.rfind("-", 0, start(items[i1]))
    return line_start(text, dash), next_line(text, end(text, items[i2 - 1])), ""
