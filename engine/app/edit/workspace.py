"""An opened diagram and the files it is made of, as the editor sees them.

A `Workspace` holds one `Document` per file (the top diagram and the subsystem files it has
opened so far), loads the diagram from the edited texts (`load(path, texts=...)`, so unsaved
edits are what is checked) and resolves a level path such as ``controller/vertical`` to the
file and the mapping inside it where that level's blocks are written (a subsystem written
inline lives in its parent's file).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...format.diagram import BlockSpec, Diagram, load
from ...base.errors import DiagramError
from .document import Document


class OpError(Exception):
    """A bad operation: its message (without the op's index) and a hint."""

    def __init__(self, message: str, hint: str = "") -> None:
        super().__init__(message)
        self.message, self.hint = message, hint


@dataclass
class Level:
    """One diagram level: the loaded `diagram`, the `doc` it is written in, the mapping `keys`
    from that file's root to it, and the `chain` of subsystem block names from the top."""

    diagram: Diagram
    doc: Document
    keys: tuple[str, ...]
    chain: tuple[str, ...]
    parent: "Level | None" = None

    @property
    def path(self) -> str:
        return "/".join(self.chain)

    def mapping(self) -> Any:
        return self.doc.mapping_at(self.keys)

    def block(self, name: str) -> BlockSpec:
        spec = self.diagram.blocks.get(name)
        if spec is None:
            raise OpError(f"no block '{name}'{self.where()}", hint=near_hint(name, self.diagram.blocks, "blocks"))
        return spec

    def where(self) -> str:
        return f" in subsystem '{self.path}'" if self.chain else ""


def a(word: str) -> str:
    """'a Gain', 'an Integrator'."""
    return ("an " if word[:1].lower() in "aeiou" else "a ") + word


def near_hint(word: str, options: Any, what: str = "") -> str:
    import difflib
    options = [str(o) for o in options]
    near = difflib.get_close_matches(str(word), options, n=1)
    if near:
        return f"did you mean '{near[0]}'?"
    return f"{what or 'choices'}: {', '.join(options)}" if options and len(options) <= 12 else ""


class Workspace:
    """The top diagram file (`path`) and the documents of the files edited through it."""

    def __init__(self, path: str | Path, docs: dict[str, Document] | None = None) -> None:
        self.path = Path(path)
        self.shown = str(path)
        self.docs: dict[str, Document] = {} if docs is None else docs   # shared with another workspace, if given
        self.notes: list[str] = []       # what the last apply wants said (a rename that left other diagrams)
        self.top = self.document(self.path, self.shown)

    def document(self, path: Path, shown: str) -> Document:
        key = str(path.resolve())
        if key not in self.docs:
            self.docs[key] = Document(path, shown)
        return self.docs[key]

    def texts(self) -> dict[str, str]:
        return {key: doc.text for key, doc in self.docs.items()}

    def snapshot(self) -> dict[str, str]:
        return self.texts()

    def restore(self, snapshot: dict[str, str]) -> None:
        for key, doc in self.docs.items():
            doc.text = snapshot.get(key, doc.original)

    def changed(self) -> list[Document]:
        return [doc for doc in self.docs.values() if doc.changed]

    def load(self) -> Diagram:
        """The diagram as edited (structure checked as `load` does; nothing evaluated)."""
        return load(self.path, texts=self.texts())

    def level(self, chain: tuple[str, ...], diagram: Diagram | None = None) -> Level:
        """The level reached through the subsystem blocks `chain` (() is the top)."""
        lvl = Level(diagram or self.load(), self.top, (), ())
        for name in chain:
            spec = lvl.block(name)
            if spec.type != "Subsystem" or spec.sub is None:
                raise OpError(f"'{'/'.join(lvl.chain + (name,))}' is {a(spec.type)} block, not a subsystem",
                              hint="a path names subsystems down to a block: SUB/BLOCK")
            where = spec.params.get("diagram")
            if isinstance(where, dict):  # written inline, in the parent's file
                lvl = Level(spec.sub, lvl.doc, lvl.keys + ("blocks", name, "diagram"), lvl.chain + (name,), lvl)
            else:
                doc = self.document(Path(spec.sub.path), spec.sub.file)
                lvl = Level(spec.sub, doc, (), lvl.chain + (name,), lvl)
        return lvl


def split_path(text: Any, what: str) -> tuple[tuple[str, ...], str]:
    """'SUB/INNER/NAME' -> (('SUB', 'INNER'), 'NAME')."""
    if not isinstance(text, str) or not text.strip():
        raise OpError(f"'{what}' must be a non-empty string, not {text!r}",
                      hint="a block is named NAME, or SUB/NAME inside a subsystem")
    parts = text.strip().split("/")
    if any(not p for p in parts):
        raise OpError(f"'{what}' {text!r} has an empty part", hint="write SUB/NAME, without a leading or double '/'")
    return tuple(parts[:-1]), parts[-1]


def located(exc: DiagramError) -> str:
    """A DiagramError as one line, 'file:line:col: message', for use inside another message."""
    where = f"{exc.path}: " if exc.path else ""
    return f"{exc.loc}: {where}{exc.message}"
