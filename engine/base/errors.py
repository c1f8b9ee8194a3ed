"""Errors that carry a place: file, line, column and the block/port path.

A `DiagramError` is a user mistake in a diagram or on the command line; the CLI
prints it as ``file:line:col: error: message`` (plus a hint line) and exits 2.
A `SimulationFault` is a numeric fault found while stepping; the CLI exits 1
after writing what was recorded so far. An `OutputError` is a failure to write the
output (full disk, read-only file system); the CLI exits 1.
"""
from __future__ import annotations

import errno
import os
from dataclasses import dataclass


def printable(text: str) -> str:
    """`text` with every character a terminal would not show as itself escaped as Python
    writes it in a string literal (``\\n``, ``\\x1b``, ``\\u202e``): control characters,
    terminal escape sequences, bidirectional controls, zero-width and other format
    characters, line separators, spaces other than ' ' (what `str.isprintable` refuses).
    Messages pass every text through it, so nothing a diagram says can move the cursor,
    reorder a line or hide in it."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


@dataclass(frozen=True)
class Location:
    """A place in a diagram file; line and column are 1-based (0 = unknown)."""

    file: str = "<diagram>"
    line: int = 0
    col: int = 0

    def __str__(self) -> str:
        if self.line:
            return f"{printable(self.file)}:{self.line}:{self.col}"
        return printable(self.file)


class DiagramError(Exception):
    """An invalid diagram, parameter or usage, with its location and a hint."""

    def __init__(self, message: str, loc: Location | None = None, *,
                 path: str = "", hint: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.loc = loc or Location()
        self.path = path
        self.hint = hint

    def format(self) -> str:
        """``file:line:col: error: path: message`` and, if there is one, ``  hint: ...`` on a
        second line; invisible and control characters escaped (`printable`)."""
        where = f"{printable(self.path)}: " if self.path else ""
        text = f"{self.loc}: error: {where}{printable(self.message)}"
        if self.hint:
            text += f"\n  hint: {printable(self.hint)}"
        return text

    def __str__(self) -> str:
        return self.format()


class SimulationFault(Exception):
    """A numeric fault while stepping: names the block, port, time and step."""

    def __init__(self, message: str, *, block: str = "", port: str = "",
                 t: float = float("nan"), step: int = -1, hint: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.block = block
        self.port = port
        self.t = t
        self.step = step
        self.hint = hint

    def format(self) -> str:
        where = printable(f"{self.block}.{self.port}: " if self.port else f"{self.block}: ") if self.block else ""
        text = f"runtime error: {where}{printable(self.message)} (t = {self.t:.9g} s, step {self.step})"
        if self.hint:
            text += f"\n  hint: {printable(self.hint)}"
        return text

    def __str__(self) -> str:
        return self.format()


COMMAND_LINE = Location("<command line>")


class Origin(str):
    """A param override's name or value that remembers where it was written: ``label`` is how a
    message names it (``--set w``, ``--sweep-file cases.csv, column 2 'w'``) and ``loc`` where it
    points. A plain ``str`` override is taken to come from ``--set`` on the command line."""

    label: str
    loc: Location

    def __new__(cls, text: str, label: str, loc: Location) -> "Origin":
        self = super().__new__(cls, text)
        self.label, self.loc = label, loc
        return self


def origin_label(name: str) -> str:
    """How messages name the override `name`: its `Origin` label, else ``--set NAME``."""
    return name.label if isinstance(name, Origin) else f"--set {name}"


def origin_loc(item: object) -> Location:
    """Where the override name or value `item` was written (the command line unless it says)."""
    return item.loc if isinstance(item, Origin) else COMMAND_LINE


#: What to try when writing fails, by errno.
_WRITE_HINTS = {
    errno.ENOSPC: "the device is full: free some space, record less (--record-every K, fewer signals) "
                  "or choose an --out on another device",
    errno.EDQUOT: "the disk quota is used up: free some space or choose an --out on another device",
    errno.EROFS: "the file system is read-only: choose an --out on a writable one",
    errno.EACCES: "permission denied: choose an --out in a folder you can write to",
    errno.EPERM: "permission denied: choose an --out in a folder you can write to",
}


class OutputError(Exception):
    """Writing a run's output failed (a full disk, a read-only file system, an I/O error):
    names the file and the operating system's reason; the CLI exits 1."""

    def __init__(self, path: str | os.PathLike, cause: OSError, *, action: str = "write", hint: str = "") -> None:
        self.path = str(path)
        self.cause = cause
        self.action = action
        self.reason = cause.strerror or str(cause)
        self.hint = hint or _WRITE_HINTS.get(cause.errno or 0, "")
        super().__init__(self.format())

    def format(self, shown: str | os.PathLike | None = None) -> str:
        """The message, naming `shown` (e.g. the final path of a file written in a temporary folder)
        instead of the path actually written."""
        text = f"output error: cannot {self.action} {shown if shown is not None else self.path}: {self.reason}"
        if self.hint:
            text += f"\n  hint: {self.hint}"
        return text

    def __str__(self) -> str:
        return self.format()


@dataclass(frozen=True)
class DiagramWarning:
    """Something in a diagram that works but may not mean what its author meant (or what other
    tools read); the CLI prints it as ``file:line:col: warning: message`` (plus a hint line)."""

    message: str
    loc: Location = Location()
    hint: str = ""

    def format(self) -> str:
        text = f"{self.loc}: warning: {self.message}"
        if self.hint:
            text += f"\n  hint: {self.hint}"
        return text

    def __str__(self) -> str:
        return self.format()
