"""Saving: atomic (no temporary left, permissions kept), one backup of what was replaced, and a
refusal, with nothing written, when a file changed on disk since it was opened."""
from __future__ import annotations

import os

import pytest

from blockrun.engine.app.edit import Workspace, apply, backup_path, save
from blockrun.engine.base.errors import DiagramError

SET_W = [{"op": "set", "path": "params.w", "value": 3}]


def test_the_backup_holds_what_the_save_replaced(mass_spring):
    first = mass_spring.read_bytes()
    os.chmod(mass_spring, 0o640)
    ws = Workspace(mass_spring)
    apply(ws, SET_W)
    assert [d.shown for d in save(ws)] == [str(mass_spring)]
    assert backup_path(mass_spring) == mass_spring.with_name("mass_spring.yaml.bak")
    assert backup_path(mass_spring).read_bytes() == first
    assert b"  w: 3\n" in mass_spring.read_bytes() and (mass_spring.stat().st_mode & 0o777) == 0o640
    second = mass_spring.read_bytes()
    apply(ws, [{"op": "set", "path": "params.w", "value": 4}])  # the same workspace saves again
    save(ws)
    assert backup_path(mass_spring).read_bytes() == second  # one backup: the previous save's
    assert sorted(p.name for p in mass_spring.parent.iterdir() if "mass_spring" in p.name) == \
        ["mass_spring.yaml", "mass_spring.yaml.bak"]  # no temporary file left behind


def test_a_file_changed_on_disk_is_not_overwritten(mass_spring):
    ws = Workspace(mass_spring)
    apply(ws, SET_W)
    mass_spring.write_text(mass_spring.read_text() + "# someone else's edit\n")
    changed = mass_spring.read_bytes()
    with pytest.raises(DiagramError, match="the file changed on disk since it was opened") as info:
        save(ws)
    assert "reload" in info.value.hint
    assert mass_spring.read_bytes() == changed and not backup_path(mass_spring).exists()
    assert ws.top.changed  # the edits are still there, to redo on the reloaded file


def test_no_file_is_written_when_one_of_them_changed_on_disk(shipped):
    top, vertical = shipped / "quad_fl.yaml", shipped / "quad_fl" / "vertical.yaml"
    ws = Workspace(top)
    apply(ws, [{"op": "set", "path": "params.k1_z", "value": 3},
               {"op": "set", "path": "controller/vertical/params.k1_z", "value": 3}])
    vertical.write_text(vertical.read_text().replace("k2_z: 10.0", "k2_z: 11.0"))
    before = top.read_bytes()
    with pytest.raises(DiagramError, match="changed on disk"):
        save(ws)
    assert top.read_bytes() == before


def test_a_deleted_file_counts_as_changed(mass_spring):
    ws = Workspace(mass_spring)
    apply(ws, SET_W)
    mass_spring.unlink()
    with pytest.raises(DiagramError, match="changed on disk"):
        save(ws)
    assert not mass_spring.exists()


def test_a_symbolic_link_is_written_through(mass_spring, tmp_path):
    link = tmp_path / "link.yaml"
    link.symlink_to(mass_spring)
    ws = Workspace(link)
    apply(ws, SET_W)
    save(ws)
    assert link.is_symlink() and b"  w: 3\n" in mass_spring.read_bytes()


def test_an_invalid_diagram_is_saved_only_by_choice(mass_spring):
    data = mass_spring.read_bytes()
    ws = Workspace(mass_spring)
    assert not apply(ws, [{"op": "disconnect", "to": "acc.in2"}]).valid
    with pytest.raises(DiagramError, match="input 'in2' is not connected"):
        save(ws)
    assert mass_spring.read_bytes() == data
    save(ws, allow_invalid=True)
    assert b"inputs: [kx]}" in mass_spring.read_bytes() and backup_path(mass_spring).read_bytes() == data
