"""``--sweep-file FILE.csv``: a table of instances, one column per param, one row per instance.

The header names params as ``--set`` does (``k1_z``, ``ctl.gain.gain``); each cell is a value
or an expression. Names and cells are `Origin` strings, so a message about one (an unknown
param, a bad value) points at its line and column in the file. Blank lines are skipped; the
file is read with `textfile.read_text` (bounded, regular files only, UTF-8, BOM dropped).
"""
from __future__ import annotations

import csv
import io

from ..base import limits
from ..base.errors import COMMAND_LINE, DiagramError, Location, Origin
from ..base.textfile import read_text

EXAMPLE = "e.g. 'k1_z,k2_z' then '2,10' and '8,6'"


def read_sweep_file(file: str) -> list[dict[str, str]]:
    """The instances of `file`, each ``{param name: value text}`` (both `Origin`s)."""
    try:
        text = read_text(file)
    except DiagramError as exc:
        if exc.loc.line:  # inside the file (bad UTF-8): located there
            raise
        raise DiagramError(f"--sweep-file {file}: {exc.message}", COMMAND_LINE, hint=exc.hint) from None
    rows = []  # (line number, raw line, cells) of each non-blank row
    lines = text.splitlines()
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        for cells in reader:
            if any(c.strip() for c in cells):
                line = reader.line_num
                rows.append((line, lines[line - 1] if line <= len(lines) else "", cells))
                limits.check_instances(len(rows) - 1, Location(file, line, 1), f"--sweep-file {file}")
    except csv.Error as exc:  # a NUL byte, or a quote left open at the end
        raise DiagramError(f"--sweep-file {file}: not a CSV table: {exc}", Location(file, reader.line_num, 1),
                           hint="one header line of param names, then one row of values per instance") from None
    if len(rows) < 2:
        raise DiagramError(f"--sweep-file {file}: needs a header line and at least one row",
                           Location(file, 1, 1), hint=EXAMPLE)
    line, raw, header = rows[0]
    names = [Origin(c.strip(), f"--sweep-file column {j + 1} '{c.strip()}'", Location(file, line, col))
             for j, (c, col) in enumerate(zip(header, _columns(raw, header)))]
    out = []
    for line, raw, cells in rows[1:]:
        if len(cells) != len(names):
            raise DiagramError(f"row has {len(cells)} values for {len(names)} columns", Location(file, line, 1),
                               hint=f"the header has {len(names)} names: {', '.join(names)}")
        out.append({n: Origin(v.strip(), f"{n.label}, line {line}", Location(file, line, col))
                    for n, v, col in zip(names, cells, _columns(raw, cells))})
    return out


def _columns(raw: str, cells: list[str]) -> list[int]:
    """1-based character column where each cell's text starts in `raw` (its first non-blank
    character; a quoted cell points at its quote). A row spread over several lines by a quoted
    line break points at column 1."""
    cols, at = [], 0
    for cell in cells:
        if at > len(raw):
            return cols + [1] * (len(cells) - len(cols))
        start = at
        while start < len(raw) and raw[start] == " ":
            start += 1
        cols.append(start + 1)
        if raw[start:start + 1] == '"':  # quoted: skip to the closing quote ("" is an escaped one)
            end = start + 1
            while end < len(raw):
                if raw[end] == '"' and raw[end + 1:end + 2] != '"':
                    break
                end += 2 if raw[end] == '"' else 1
            nxt = raw.find(",", end)
        else:
            nxt = raw.find(",", start)
        at = (nxt if nxt >= 0 else len(raw)) + 1
    return cols
