"""Helpers of the editor tests: a private copy of the shipped diagrams, edits applied to it and
the lines they changed (difflib), and a short run of the edited diagram."""
from __future__ import annotations

import difflib
import shutil
from pathlib import Path

import pytest

from blockrun.engine.app.cli import main
from blockrun.engine.app.edit import Workspace, apply, save

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def shipped(tmp_path: Path) -> Path:
    """A copy of diagrams/ in a temporary folder (edits never touch the checkout)."""
    return Path(shutil.copytree(ROOT / "diagrams", tmp_path / "diagrams"))


def changed_lines(before: str, after: str) -> tuple[list[str], list[str]]:
    """(lines removed, lines added) from `before` to `after`, as difflib's ndiff sees them."""
    diff = list(difflib.ndiff(before.splitlines(), after.splitlines()))
    return [d[2:] for d in diff if d.startswith("- ")], [d[2:] for d in diff if d.startswith("+ ")]


def edit_and_save(path: Path, ops: list) -> dict[Path, tuple[list[str], list[str]]]:
    """Apply `ops` to the diagram at `path` (it must validate), save, and return each changed
    file's (removed, added) lines."""
    before = {p: p.read_text() for p in path.parent.rglob("*.yaml")}
    ws = Workspace(path)
    result = apply(ws, ops)
    assert result.valid, result.error.format()
    save(ws)
    return {p: changed_lines(text, p.read_text()) for p, text in before.items() if p.read_text() != text}


def runs(path: Path, tmp_path: Path, t_end: str = "0.01") -> None:
    """The diagram runs for `t_end` seconds from the command line (exit 0)."""
    assert main(["run", str(path), "--t-end", t_end, "--out", str(tmp_path / "out"), "--quiet"]) == 0


@pytest.fixture
def mass_spring(shipped: Path) -> Path:
    return shipped / "mass_spring.yaml"
