"""The one rule for names a user writes: blocks, ports, params, record columns, files.

Every name a diagram gives ends up somewhere other than the diagram: in references
(``block.port``), in generated Python code, in CSV headers a spreadsheet opens, in DOT and
Mermaid text, in file and folder names, in messages on a terminal. Rather than escaping
each name for each of those places, the loader admits only names that are safe in all of
them, and this module is the one place that says which.

One alphabet: the POSIX portable file-name characters, ASCII letters, digits, ``_``, ``.``
and ``-`` (`NAME_CHARS`). No space, no other punctuation, no control, format or
bidirectional-control character, nothing outside ASCII (so no two names look the same and
differ). The kinds of name take what their use allows from it:

=============  ==============================================  =====================================
kind           rule                                            why
=============  ==============================================  =====================================
identifier     a letter or ``_``, then letters, digits, ``_``  block, port and param names: used in
                                                               references ``a.b``, expressions and
                                                               generated code
column         a letter, digit or ``_``, then any of           record columns: CSV headers (no ``,``
               `NAME_CHARS`                                    or quotes; no leading ``= + - @``, which
                                                               spreadsheets run as formulas)
file name      a column that does not end with ``.``, is not   diagram names (the folder out/<name>/)
               a Windows device name (CON, PRN, AUX, NUL,      and plot names (<name>.png): never
               COM1-9, LPT1-9, with any extension) and has at  ``.``, ``..``, a separator, a hidden
               most `MAX_FILE_NAME_CHARS` characters            file or an option-like ``-name``
=============  ==============================================  =====================================

`problem(kind, text)` says what is wrong with a name (None if nothing), `safe_spelling`
suggests a name that passes, `check` raises the located `DiagramError` with that
suggestion as the hint. `path_inside` is the guard at the point of writing: a path built
from a name must stay in its folder. `printable` escapes what a terminal would not show
(messages use it for every text they quote).
"""
from __future__ import annotations

import re
import string
from pathlib import Path

from .errors import DiagramError, Location, printable

__all__ = ["NAME_CHARS", "IDENTIFIER", "COLUMN", "FILE_NAME", "MAX_FILE_NAME_CHARS", "WINDOWS_DEVICES",
           "rule", "schema_pattern", "problem", "is_valid", "safe_spelling", "check", "path_inside", "printable"]

#: every character any name may contain (POSIX portable file-name character set)
NAME_CHARS = frozenset(string.ascii_letters + string.digits + "_.-")
_IDENT_CHARS = frozenset(string.ascii_letters + string.digits + "_")
_IDENT_START = frozenset(string.ascii_letters + "_")
_COLUMN_START = _IDENT_CHARS

IDENTIFIER, COLUMN, FILE_NAME = "identifier", "column", "file name"
KINDS = (IDENTIFIER, COLUMN, FILE_NAME)
#: longest diagram or plot name: a folder or file name, with room for a suffix under the
#: 255 bytes most file systems allow, and short enough for Windows paths
MAX_FILE_NAME_CHARS = 100
#: names Windows reserves for devices, in any case and with any extension (nul.txt too)
WINDOWS_DEVICES = frozenset(["con", "prn", "aux", "nul"] + [f"com{i}" for i in range(1, 10)]
                            + [f"lpt{i}" for i in range(1, 10)])

_RULE_TEXT = {
    IDENTIFIER: "must be an identifier (ASCII letters, digits and '_', not starting with a digit)",
    COLUMN: "may contain only ASCII letters, digits, '_', '.' and '-', and must start with a letter, "
            "a digit or '_'",
    FILE_NAME: "may contain only ASCII letters, digits, '_', '.' and '-', must start with a letter, "
               "a digit or '_' and must be a portable file name",
}


def rule(kind: str) -> str:
    """The rule for a name of `kind`, as a message says it ("must be an identifier (...)")."""
    return _RULE_TEXT[kind]


def problem(kind: str, text: object) -> str | None:
    """What is wrong with `text` as a name of `kind` (a short phrase), or None if it is a valid name.

    A valid name is recognised by one regular expression (`schema_pattern`, the one the JSON
    Schema gives editors; several times faster than `explain`, which says why a name is
    refused; tests/engine/test_names.py checks that the two agree on every name)."""
    if kind not in KINDS:
        raise ValueError(f"unknown kind of name {kind!r}")
    if isinstance(text, str) and _VALID[kind].fullmatch(text):
        return None
    return explain(kind, text) or f"it is not a valid {kind}"


def explain(kind: str, text: object) -> str | None:
    """The rule for `kind` checked character by character: the first thing wrong with `text`
    (a short phrase), or None."""
    if not isinstance(text, str):
        return "it is not a string"
    if not text:
        return "it is empty"
    bad = next((c for c in text if c not in NAME_CHARS), None)
    if bad is not None:
        return f"{bad!r} is not allowed"
    if kind == IDENTIFIER:
        if text[0] not in _IDENT_START:
            return f"it starts with {text[0]!r}"
        bad = next((c for c in text if c not in _IDENT_CHARS), None)
        return f"{bad!r} is not allowed" if bad is not None else None
    if text[0] not in _COLUMN_START:
        return f"it starts with {text[0]!r}"
    if kind == FILE_NAME:
        if text.endswith("."):
            return "it ends with '.'"
        if text.split(".")[0].lower() in WINDOWS_DEVICES:
            return f"{text.split('.')[0]!r} is a device name on Windows"
        if len(text) > MAX_FILE_NAME_CHARS:
            return f"it is longer than {MAX_FILE_NAME_CHARS} characters"
    return None


def is_valid(kind: str, text: object) -> bool:
    return problem(kind, text) is None


def safe_spelling(kind: str, text: object, fallback: str = "name") -> str:
    """A name of `kind` close to `text` that passes `problem` (else `fallback`): each character
    outside the kind's alphabet becomes '_', leading and trailing '_ . -' go, an identifier
    that would start with a digit gets a '_' in front, a Windows device name a '_' after it."""
    raw = text if isinstance(text, str) else str(text)
    keep = _IDENT_CHARS if kind == IDENTIFIER else NAME_CHARS
    out = "".join(c if c in keep else "_" for c in raw.strip()).strip("_.-")
    if kind == IDENTIFIER and out and out[0] not in _IDENT_START:
        out = "_" + out
    if kind == FILE_NAME:
        out = out[:MAX_FILE_NAME_CHARS].rstrip("_.-")
        stem, dot, rest = out.partition(".")
        if stem.lower() in WINDOWS_DEVICES:
            out = f"{stem}_{dot}{rest}"
    return out if is_valid(kind, out) else fallback


def check(kind: str, text: object, loc: Location, what: str, why: str, *, path: str = "",
          fallback: str = "name") -> str:
    """Return `text` if it is a valid name of `kind`, else raise a located `DiagramError`:
    "<what> <text> <rule>: <problem>", hinting `why` and a safe spelling.
    `what` names the name ("block name"); `why` says where the name is used."""
    trouble = problem(kind, text)
    if trouble is None:
        return text  # type: ignore[return-value]
    shown = repr(text) if isinstance(text, str) else f"{text!r} ({type(text).__name__})"
    raise DiagramError(f"{what} {shown} {rule(kind)}: {trouble}", loc, path=path,
                       hint=f"{why}: write it as {safe_spelling(kind, text, fallback)!r}")


def _any_case(word: str) -> str:
    return "".join(f"[{c.upper()}{c.lower()}]" if c.isalpha() else c for c in word)


def schema_pattern(kind: str) -> str:
    """The rule for `kind` as a JSON Schema (ECMA-262) regular expression, for editors."""
    if kind == IDENTIFIER:
        return r"^[A-Za-z_][A-Za-z0-9_]*$"
    if kind == COLUMN:
        return r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$"
    stems = ["con", "prn", "aux", "nul", "com[1-9]", "lpt[1-9]"]
    devices = "|".join(_any_case(w) for w in stems)
    return (rf"^(?!(?:{devices})(?:\.|$))"
            rf"[A-Za-z0-9_](?:[A-Za-z0-9_.\-]{{0,{MAX_FILE_NAME_CHARS - 2}}}[A-Za-z0-9_\-])?$")


#: the valid names of each kind (fullmatch: '$' alone would also accept a final line break)
_VALID = {kind: re.compile(schema_pattern(kind)) for kind in KINDS}


def path_inside(folder: str | Path, name: str, what: str = "a file") -> Path:
    """``folder / name``, after checking that it stays inside `folder`: `name` must be one
    path component (no separator, not '.' or '..'), and the path, with symbolic links
    resolved, must be `name` directly in the resolved `folder`. This is the last guard
    before writing a file or folder named from user data (names are also checked at load).
    Raises a `DiagramError` that names the path."""
    folder = Path(folder)
    target = folder / name
    component = (isinstance(name, str) and name not in ("", ".", "..") and "/" not in name
                 and "\\" not in name and "\0" not in name and Path(name).name == name)
    if component:
        try:
            inside = target.resolve().parent == folder.resolve()
        except (OSError, RuntimeError, ValueError):  # a symlink loop, or a path the OS refuses
            inside = False
        if inside:
            return target
    raise DiagramError(f"refusing to write {what} at {printable(str(target))}: it would not be "
                       f"directly inside {printable(str(folder))}", Location("<command line>"),
                       hint="names that become files and folders are single components "
                            "(no '/', '\\', '.' or '..'), and the place they name must not be a "
                            "symbolic link out of the folder")
