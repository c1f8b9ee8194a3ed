"""Editing diagram files in place: the operations of `blockrun edit --apply` and of the editor page.

    ws = Workspace("diagrams/quad_fl.yaml")
    result = apply(ws, [{"op": "set", "path": "params.k1_z", "value": "3.0"}])
    if result.valid:
        save(ws)

`apply` edits the texts of the files (the top diagram and the subsystem files it reaches)
at the YAML nodes the operations change, and validates the result with the engine; `save`
writes the edited files atomically, with one backup each, unless they changed on disk.
docs/editor.md describes the operations.
"""
from .operations import OPS, ApplyResult, apply, check
from .save import backup_path, save
from .workspace import OpError, Workspace

__all__ = ["OPS", "ApplyResult", "OpError", "Workspace", "apply", "backup_path", "check", "save"]
