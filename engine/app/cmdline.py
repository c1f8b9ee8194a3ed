"""Values a person types on the command line: ``--set NAME=VALUE``, numbers such as
``--dt 1/200``, and comma-separated value lists (``--sweep k=1,2,min(3, 4)``).

Shared by the commands that take them (run, fly, replay, Monte Carlo, the editor's --set);
every bad value is a `DiagramError` located at ``<command line>`` with an example.
"""
from __future__ import annotations

from typing import Any, Sequence

from ..base.errors import DiagramError, Location


def parse_sets(sets: Sequence[str]) -> dict[str, str]:
    """The --set NAME=VALUE items as {name: value text}; a value in [...] is parsed as a YAML list."""
    out: dict[str, str] = {}
    for item in sets:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or not name or not value.strip():
            raise DiagramError(f"--set {item!r}: expected NAME=VALUE", Location("<command line>"),
                               hint="for example --set k1_z=8 or --set kx.gain=-4")
        value = value.strip()
        if value.startswith("["):  # a vector or matrix: YAML flow syntax, e.g. [1, 2, deg(30)]
            from ..format.yamlio import parse_yaml
            parsed = parse_yaml(value, "<command line>")
            if not isinstance(parsed, list):
                raise DiagramError(f"--set {item!r}: expected a list like [1, 2, 3]", Location("<command line>"))
            out[name] = _plain(parsed)
        else:
            out[name] = value
    return out


def _plain(value: Any) -> Any:
    return [_plain(v) for v in value] if isinstance(value, list) else value


def number(text: str | None, what: str) -> float | None:
    """The number `text` spells (a constant expression such as 1/200), None for None; `what` names the option."""
    if text is None:
        return None
    from ..base.expr import ExprError, evaluate, parse
    try:
        parsed = parse(text)
        if parsed.names:
            raise ExprError(f"unknown name '{sorted(parsed.names)[0]}'")
        return float(evaluate(parsed, {}))
    except (ExprError, TypeError, ValueError):
        raise DiagramError(f"{what} {text!r} is not a number", Location("<command line>"),
                           hint=f"for example {what} 0.01 (an expression such as 1/200 is fine)") from None


def split_values(text: str) -> list[str]:
    """Split 'a,b,min(c, d)' at the commas outside parentheses."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        depth += (ch in "([") - (ch in ")]")
        if ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    parts.append(cur.strip())
    return parts
