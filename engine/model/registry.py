"""Block types by name. Library and third-party blocks arrive through the
``blockrun.blocks`` entry-point group (the built-in library is one such entry)."""
from __future__ import annotations

import difflib

from .block import Block

_REGISTRY: dict[str, type[Block]] = {}
_loaded = False


def register(cls: type[Block]) -> type[Block]:
    """Class decorator: make `cls` available as ``type: <cls.type_name>``."""
    if not (isinstance(cls, type) and issubclass(cls, Block)):
        raise TypeError(f"register() takes a Block subclass, not {cls!r}")
    name = cls.type_name
    old = _REGISTRY.get(name)
    if old is not None and old is not cls:
        raise TypeError(f"block type '{name}' is registered twice: {old.__module__} and {cls.__module__}")
    _REGISTRY[name] = cls
    return cls


def _load_entry_points() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    from importlib import metadata  # here, not at import: a cached run never looks a type up
    from .structural import STRUCTURAL
    for cls in STRUCTURAL:
        register(cls)
    for ep in sorted(metadata.entry_points(group="blockrun.blocks"), key=lambda e: (e.name != "core", e.name)):
        loaded = ep.load()
        register_all = getattr(loaded, "register_all", None)  # a package that imports its modules on demand
        if callable(register_all):
            register_all()


def get(name: str) -> type[Block] | None:
    _load_entry_points()
    return _REGISTRY.get(name)


def suggest(name: str) -> str:
    """A 'did you mean' hint for an unknown type name."""
    _load_entry_points()
    near = difflib.get_close_matches(name, _REGISTRY, n=1, cutoff=0.6)
    if not near:
        lower = {k.lower(): k for k in _REGISTRY}
        if name.lower() in lower:
            near = [lower[name.lower()]]
    return f"did you mean '{near[0]}'?" if near else "run 'blockrun blocks' to list the block types"


def all_types() -> dict[str, type[Block]]:
    _load_entry_points()
    return dict(sorted(_REGISTRY.items()))
