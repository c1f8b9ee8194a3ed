"""An unedited save is byte-identical: every shipped diagram and subsystem file, and files
with CRLF line ends or a byte-order mark; writing a value as it already is changes nothing."""
from __future__ import annotations

from pathlib import Path

import pytest

from blockrun.engine.app.edit import Workspace, apply, save
from blockrun.engine.app.edit.document import Document

from .conftest import ROOT

SHIPPED = sorted(p.relative_to(ROOT / "diagrams") for p in (ROOT / "diagrams").rglob("*.yaml"))


def test_there_are_shipped_files_to_check():
    assert len(SHIPPED) >= 15 and Path("quad_fl/vertical.yaml") in SHIPPED


@pytest.mark.parametrize("rel", SHIPPED, ids=str)
def test_an_unedited_file_saves_byte_identical(shipped, rel):
    path = shipped / rel
    data, mtime = path.read_bytes(), path.stat().st_mtime_ns
    doc = Document(path, str(path))
    assert doc.encoded() == data and not doc.changed
    doc.root()  # composes: the node tree is there to edit
    ws = Workspace(path)
    result = apply(ws, [], validate=False)
    assert result.changed == [] and save(ws) == []
    assert path.read_bytes() == data and path.stat().st_mtime_ns == mtime
    assert not path.with_name(path.name + ".bak").exists()


def test_setting_every_param_to_the_text_it_has_changes_no_byte(shipped):
    top = shipped / "quad_fl.yaml"
    ops = []
    for prefix, file in (("", top), ("controller/", shipped / "quad_fl" / "controller.yaml"),
                         ("controller/vertical/", shipped / "quad_fl" / "vertical.yaml")):
        params = Workspace(file).load().params
        ops += [{"op": "set", "path": f"{prefix}params.{k}", "value": v}
                for k, v in params.items()]
    before = {p: p.read_bytes() for p in shipped.rglob("*.yaml")}
    ws = Workspace(top)
    assert len(ops) > 60 and apply(ws, ops).valid
    save(ws)
    assert {p: p.read_bytes() for p in shipped.rglob("*.yaml")} == before


@pytest.mark.parametrize("bom, newline", [("", "\r\n"), ("\ufeff", "\n"), ("\ufeff", "\r\n")])
def test_crlf_and_byte_order_mark_survive_an_edit(tmp_path, bom, newline):
    lines = ["blockrun: 1", "params:", "  w: 2.0   # rad/s", "blocks:",
             "  c: {type: Constant, value: w}", "record: {c: c}", ""]
    path = tmp_path / "d.yaml"
    path.write_bytes((bom + newline.join(lines)).encode("utf-8"))
    ws = Workspace(path)
    assert save(ws) == [] and path.read_bytes() == (bom + newline.join(lines)).encode()
    assert apply(ws, [{"op": "set", "path": "params.w", "value": 3},
                      {"op": "move", "name": "c", "x": 10, "y": 20}]).valid
    save(ws)
    lines[2] = "  w: 3     # rad/s"  # the comment stays in its column
    lines[-1:] = ["layout:", "  c: [10, 20]", ""]
    assert path.read_bytes() == (bom + newline.join(lines)).encode()
