"""The levels written at one place (`twins`: a subsystem file used by several subsystem blocks),
and the other diagrams that use a file: the top diagrams (and subsystem files) in the folder
tree of the diagram being edited that reach it as a subsystem, each opened as a workspace of
its own over the same edited texts.

A rename inside a subsystem file changes the names its parents refer to (``sub.block.port``),
so a parent that is not followed breaks; as a Simulink user expects of a referenced model, the
editor finds those parents and neither breaks them silently nor edits them unasked
(references.rename_block, docs/editor.md).
"""
from __future__ import annotations

from pathlib import Path

from ...base.errors import DiagramError
from .workspace import Level, OpError, Workspace

#: The most YAML files looked at in the folder tree.
MAX_FILES = 2000


def diagram_files(root: Path) -> list[Path]:
    """The YAML files under `root` that may be diagrams using a subsystem file (hidden folders
    and backups left out), in a stable order."""
    out = []
    for path in sorted(root.rglob("*.yaml"))[:MAX_FILES]:
        if any(part.startswith(".") for part in path.relative_to(root).parts):
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            continue
        if "blockrun:" in text and "diagram:" in text:   # a diagram with a subsystem in it
            out.append(path)
    return out


def twins(ws: Workspace, lvl: Level) -> list[Level]:
    """`lvl` and every other level of the diagram written at the same place (the same subsystem
    file, used by several subsystem blocks), each reached through its own chain."""
    top = ws.level(())
    out: list[Level] = []

    def walk(at: Level) -> None:
        if at.doc is lvl.doc and at.keys == lvl.keys:
            out.append(at)
        for name, spec in at.diagram.blocks.items():
            if spec.type == "Subsystem" and spec.sub is not None:
                walk(ws.level(at.chain + (name,), top.diagram))
    walk(top)
    return out


def other_users(ws: Workspace, lvl: Level) -> list[tuple[Workspace, list[Level]]]:
    """Each other diagram under the edited diagram's folder that loads and reaches the level
    `lvl` (the same file, at the same place): its workspace (sharing the documents already open,
    so it sees their edited texts) and the levels at which it reaches it."""
    mine = {str(ws.path.resolve()), str(lvl.doc.path.resolve())}
    shown_root = ws.path.parent
    out = []
    for path in diagram_files(ws.path.resolve().parent):
        if str(path.resolve()) in mine:
            continue
        shown = shown_root / path.relative_to(ws.path.resolve().parent)
        try:
            other = Workspace(shown if shown.resolve() == path.resolve() else path, docs=dict(ws.docs))
            found = twins(other, lvl)
        except (DiagramError, OpError):   # not a diagram that loads: its own validation says why
            continue
        if found:
            out.append((other, found))
    return out
