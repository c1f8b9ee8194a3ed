"""One diagram file opened for editing: its text as read, its text as edited, its node tree.

The file is read as bytes and decoded without any newline translation, so that a file saved
with no edit is the same bytes (a UTF-8 byte-order mark, if any, is kept aside and written
back). The SHA-256 of the bytes read tells whether the file changed on disk since.
"""
from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import yaml

from ...base.errors import DiagramError, Location
from ...base.textfile import BOM, decode_utf8, read_text
from ...format.yamlio import parse_yaml


def file_digest(path: Path) -> str | None:
    """The SHA-256 of the file's bytes, or None if it cannot be read (gone, unreadable)."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


class Document:
    """A YAML file: `original` as opened, `text` as edited; `root()` is the edited text's node tree."""

    def __init__(self, path: Path, shown: str) -> None:
        self.path = path
        self.shown = shown
        try:
            data = path.read_bytes()
        except OSError as exc:
            read_text(path, shown)  # the loader's located message: not found, a folder, unreadable
            raise DiagramError(f"cannot read the file: {exc.strerror or exc}", Location(shown)) from None
        self.digest = hashlib.sha256(data).hexdigest()
        decoded = decode_utf8(data, shown)
        self.bom = BOM if data.startswith(BOM.encode("utf-8")) else ""
        self.original = decoded
        self.text = decoded
        self._root: tuple[str, Any] | None = None

    @property
    def changed(self) -> bool:
        return self.text != self.original

    def encoded(self) -> bytes:
        """The edited text as the bytes to write (the byte-order mark restored)."""
        return (self.bom + self.text).encode("utf-8")

    def root(self) -> yaml.MappingNode:
        """The node tree of the edited text (composed by blockrun's safe YAML 1.2 loader, which
        checks it as `load` does; composed again only after the text changed)."""
        if self._root is None or self._root[0] != self.text:
            nodes: list[Any] = []
            parse_yaml(self.text, self.shown, require_mapping=True, inspect=lambda node, _: nodes.append(node))
            self._root = (self.text, nodes[0])
        return self._root[1]

    def mapping_at(self, keys: tuple[str, ...]) -> yaml.MappingNode:
        """The mapping node reached from the root through the mapping keys `keys`."""
        node = self.root()
        for key in keys:
            for knode, vnode in node.value:
                if knode.value == key:
                    node = vnode
                    break
            else:
                raise KeyError(key)
        return node
