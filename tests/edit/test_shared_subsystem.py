"""A subsystem file used by two subsystem blocks: a rename or a delete inside it, made through either path,
follows the references above both."""
from __future__ import annotations

import json

import pytest

from .conftest import edit_and_save, runs

SUB = """\
blockrun: 1
name: scaled
blocks:
  u:   {type: Inport}
  k:   {type: Gain, gain: 2.0, inputs: [u]}
  y:   {type: Outport, inputs: [k]}
"""

TOP = """\
blockrun: 1
name: twice
simulation: {t_end: 0.1, dt: 0.01}
blocks:
  src: {type: Constant, value: 1.0}
  a:   {type: Subsystem, diagram: sub.yaml, inputs: {u: src}}
  b:   {type: Subsystem, diagram: sub.yaml, inputs: {u: a.y}}
  sum: {type: Sum, signs: "++", inputs: [a.y, b.y]}
record: {a_out: a.y, b_out: b.y}
"""


def test_a_rename_in_a_shared_subsystem_file_follows_every_parent(tmp_path):
    (tmp_path / "sub.yaml").write_text(SUB)
    top = tmp_path / "top.yaml"
    top.write_text(TOP)
    changes = edit_and_save(top, [{"op": "rename_block", "name": "b/y", "new": "out"},
                                  {"op": "rename_block", "name": "a/u", "new": "x"}])
    assert changes == {
        tmp_path / "sub.yaml": (["  u:   {type: Inport}", "  k:   {type: Gain, gain: 2.0, inputs: [u]}",
                                 "  y:   {type: Outport, inputs: [k]}"],
                                ["  x:   {type: Inport}", "  k:   {type: Gain, gain: 2.0, inputs: [x]}",
                                 "  out: {type: Outport, inputs: [k]}"]),
        top: (["  a:   {type: Subsystem, diagram: sub.yaml, inputs: {u: src}}",
               "  b:   {type: Subsystem, diagram: sub.yaml, inputs: {u: a.y}}",
               '  sum: {type: Sum, signs: "++", inputs: [a.y, b.y]}', "record: {a_out: a.y, b_out: b.y}"],
              ["  a:   {type: Subsystem, diagram: sub.yaml, inputs: {x: src}}",
               "  b:   {type: Subsystem, diagram: sub.yaml, inputs: {x: a.out}}",
               '  sum: {type: Sum, signs: "++", inputs: [a.out, b.out]}', "record: {a_out: a.out, b_out: b.out}"])}
    runs(top, tmp_path)


def test_a_delete_in_a_shared_subsystem_file_disconnects_above_every_parent(tmp_path):
    from blockrun.engine.app.edit import Workspace, apply
    (tmp_path / "sub.yaml").write_text(SUB)
    top = tmp_path / "top.yaml"
    top.write_text(TOP)
    ws = Workspace(top)
    result = apply(ws, [{"op": "delete_block", "name": "a/y"}])
    assert ws.top.text == TOP.replace(", inputs: {u: a.y}}", "}").replace(
        ', inputs: [a.y, b.y]}', "}").replace("record: {a_out: a.y, b_out: b.y}\n", "")
    assert "y:" not in ws.docs[str((tmp_path / "sub.yaml").resolve())].text
    assert result.error is not None and "not connected" in result.error.message   # b and sum lost their inputs


RENAME_Z_D = {"op": "rename_block", "name": "controller/z_d", "new": "z_ref"}
OTHER_TOPS = ("quad_fl_sensors.yaml", "tests/quad_fl_ideal_motors.yaml")


def test_a_rename_that_would_break_other_diagrams_using_the_file_is_refused_and_names_them(shipped):
    from blockrun.engine.app.edit import Workspace, apply
    from blockrun.engine.base.errors import DiagramError
    ws = Workspace(shipped / "quad_fl.yaml")
    with pytest.raises(DiagramError) as info:
        apply(ws, [RENAME_Z_D])
    message = info.value.message
    assert "'controller/z_d' is written in" in message and "quad_fl/controller.yaml" in message
    assert all(str(shipped / name) in message for name in OTHER_TOPS)
    assert "quad_fl_compact.yaml" not in message     # it uses controller_compact.yaml, not this file
    assert '"others": "update"' in info.value.hint and ws.changed() == []


def test_others_update_renames_the_references_in_every_diagram_using_the_file(shipped, tmp_path):
    changes = edit_and_save(shipped / "quad_fl.yaml", [dict(RENAME_Z_D, others="update")])
    assert sorted(p.relative_to(shipped).as_posix() for p in changes) == [
        "quad_fl.yaml", "quad_fl/controller.yaml", "quad_fl_sensors.yaml", "tests/quad_fl_ideal_motors.yaml"]
    for name in OTHER_TOPS:
        assert changes[shipped / name] == (["  z_d: {signal: controller.z_d, unit: m}"],
                                           ["  z_d: {signal: controller.z_ref, unit: m}"])
        runs(shipped / name, tmp_path)
    runs(shipped / "quad_fl.yaml", tmp_path)


def test_others_leave_renames_here_only_and_says_which_diagrams_it_left(shipped, capsys):
    from blockrun.engine.app.cli import main
    edits = shipped.parent / "edits.json"
    edits.write_text(json.dumps([dict(RENAME_Z_D, others="leave")]))
    assert main(["edit", str(shipped / "quad_fl.yaml"), "--apply", str(edits)]) == 0
    err = capsys.readouterr().err
    assert "note: left as they are, referring to 'controller/z_d' by its old name" in err
    assert all(str(shipped / name) in err for name in OTHER_TOPS)
    assert main(["validate", str(shipped / "quad_fl.yaml")]) == 0
    assert main(["validate", str(shipped / "quad_fl_sensors.yaml")]) == 2   # broken, as it was told


def test_a_bad_others_value_is_refused(shipped):
    from blockrun.engine.app.edit import Workspace, apply
    from blockrun.engine.base.errors import DiagramError
    with pytest.raises(DiagramError, match="'others' must be one of refuse, update, leave"):
        apply(Workspace(shipped / "quad_fl.yaml"), [dict(RENAME_Z_D, others="all")])
