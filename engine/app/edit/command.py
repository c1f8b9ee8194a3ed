"""`blockrun edit DIAGRAM.yaml --apply EDITS.json [--allow-invalid]`: scripted edits, saved.

The edits are applied by `operations.apply` (the code the editor page calls), the result is
validated as `blockrun validate` does, and only a valid result is saved (``--allow-invalid``
saves an invalid one, saying so). Exit 0 saved, 2 a bad edit or an invalid result (the files
left untouched).
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ...base.errors import DiagramError, Location
from ..runner import EXIT_OK, EXIT_USAGE
from ...base.textfile import read_text
from .operations import apply
from .save import save
from .workspace import Workspace


def read_edits(path: str) -> tuple[Any, list[Location]]:
    """The JSON edits file and, when it is a list, where each of its items starts."""
    text = read_text(path, path)
    decoder = json.JSONDecoder()
    try:
        ops = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DiagramError(f"invalid JSON: {exc.msg}", Location(path, exc.lineno, exc.colno),
                           hint='the edits are a JSON list, e.g. [{"op": "set", "path": "params.k", "value": 2}]') \
            from None
    locs: list[Location] = []
    if isinstance(ops, list):
        at = text.index("[") + 1
        for _ in ops:
            while text[at] in " \t\r\n,":
                at += 1
            locs.append(_location(text, path, at))
            _, at = decoder.raw_decode(text, at)
    return ops, locs


def _location(text: str, file: str, at: int) -> Location:
    line = text.count("\n", 0, at) + 1
    return Location(file, line, at - (text.rfind("\n", 0, at) + 1) + 1)


def run_edit(args: argparse.Namespace) -> int:
    ws = Workspace(args.diagram)
    ops, locs = read_edits(args.apply)
    result = apply(ws, ops, source=args.apply, op_locs=locs)
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    if result.error is not None:
        print(result.error.format(), file=sys.stderr)
        if not args.allow_invalid:
            print(f"{args.diagram}: the edited diagram is invalid, so nothing was saved "
                  "(--allow-invalid saves it anyway)", file=sys.stderr)
            return EXIT_USAGE
    written = save(ws, allow_invalid=True)  # validated above, or saved invalid by choice
    n = len(ops) if isinstance(ops, list) else 0
    if not written:
        print(f"{args.diagram}: {n} edit{'s' * (n != 1)}, no file changed")
    for doc in written:
        print(f"{doc.shown}: saved ({'INVALID, ' if result.error else ''}backup in {doc.shown}.bak)")
    if result.error is None:
        print(f"{args.diagram}: ok ({result.summary})")
    return EXIT_USAGE if result.error is not None else EXIT_OK
