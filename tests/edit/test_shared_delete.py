"""A delete inside a subsystem file that other diagrams use: refused by default, naming them and the
files that refer to the block; 'update' removes their references too (record columns with their plots,
wires from it, the wire into a deleted Inport); 'leave' deletes here only and says what it left."""
from __future__ import annotations

import json

import pytest

from blockrun.engine.app.cli import main
from blockrun.engine.app.edit import Workspace, apply
from blockrun.engine.base.errors import DiagramError

from .conftest import edit_and_save, runs

DELETE_Z_D = {"op": "delete_block", "name": "controller/z_d"}
OTHER_TOPS = ("quad_fl_sensors.yaml", "tests/quad_fl_ideal_motors.yaml")


def test_a_delete_that_would_break_other_diagrams_is_refused_and_names_them(shipped):
    ws = Workspace(shipped / "quad_fl.yaml")
    with pytest.raises(DiagramError) as info:
        apply(ws, [{"op": "move", "name": "quad", "x": 1, "y": 2}, DELETE_Z_D])
    message = info.value.message
    assert message.startswith("op 2 (delete_block): 'controller/z_d' is written in ")
    assert str(shipped / "quad_fl" / "controller.yaml") in message and "deleting it would break" in message
    assert all(str(shipped / name) in message for name in OTHER_TOPS)
    assert "quad_fl_compact.yaml" not in message and "quad_track" not in message
    assert '"others": "update"' in info.value.hint and '"others": "leave"' in info.value.hint
    assert ws.changed() == []    # the move before it is undone too


def test_only_the_diagrams_that_refer_to_the_block_are_named(shipped):
    with pytest.raises(DiagramError) as info:
        apply(Workspace(shipped / "quad_fl.yaml"), [{"op": "delete_block", "name": "controller/omega_star"}])
    assert str(shipped / "tests" / "quad_fl_ideal_motors.yaml") in info.value.message
    assert "quad_fl_sensors.yaml" not in info.value.message   # it does not refer to omega_star


def test_a_delete_no_other_diagram_refers_to_is_not_asked_about(shipped, tmp_path):
    changes = edit_and_save(shipped / "quad_fl.yaml", [{"op": "delete_block", "name": "controller/thrust"}])
    assert list(changes) == [shipped / "quad_fl" / "controller.yaml"]
    assert changes[shipped / "quad_fl" / "controller.yaml"] == (
        ["  thrust:     {type: Outport, inputs: [vertical.thrust]}"], [])
    for name in OTHER_TOPS:
        assert main(["validate", str(shipped / name)]) == 0


def test_others_update_removes_their_record_columns_and_they_still_run(shipped, tmp_path):
    ws = Workspace(shipped / "quad_fl.yaml")
    result = apply(ws, [dict(DELETE_Z_D, others="update")])
    assert result.valid and result.notes == [
        "deleted the references to 'controller/z_d' in the other diagrams that use "
        f"{shipped / 'quad_fl' / 'controller.yaml'} too: "
        f"{shipped / 'quad_fl_sensors.yaml'}, {shipped / 'tests' / 'quad_fl_ideal_motors.yaml'}"]
    from blockrun.engine.app.edit import save
    save(ws)
    for name in OTHER_TOPS:
        text = (shipped / name).read_text()
        assert "controller.z_d" not in text and "z_d:" not in text.split("record:")[1]
        assert (shipped / (name + ".bak")).is_file()
        runs(shipped / name, tmp_path)
    runs(shipped / "quad_fl.yaml", tmp_path)


def test_others_update_disconnects_their_wires_from_it_and_says_which_inputs(shipped):
    ws = Workspace(shipped / "quad_fl.yaml")
    result = apply(ws, [{"op": "delete_block", "name": "controller/omega_star", "others": "update"}])
    motors = shipped / "tests" / "quad_fl_ideal_motors.yaml"
    assert result.valid     # quad_fl itself does not use omega_star
    assert result.notes[0].endswith(f"the inputs it fed there are unconnected ({motors}: controller.omega, "
                                    "quad.omega), so they will not validate until connected")
    text = ws.docs[str(motors.resolve())].text
    assert "controller.omega_star" not in text and "omega_star: controller" not in text
    assert sorted(result.changed) == sorted([str(shipped / "quad_fl" / "controller.yaml"), str(motors)])


SUB = "blockrun: 1\nblocks:\n  u: {type: Inport}\n  v: {type: Inport}\n  k: {type: Gain, gain: 2.0, inputs: [u]}\n" \
      "  y: {type: Outport, inputs: [k]}\n"
TOP = "blockrun: 1\nsimulation: {t_end: 0.1, dt: 0.01}\nblocks:\n  c: {type: Constant, value: 1.0}\n" \
      "  s: {type: Subsystem, diagram: sub.yaml, inputs: {u: c, v: c}}\nrecord: {y: s.y}\n"


def test_others_update_removes_their_wire_into_a_deleted_inport(tmp_path):
    (tmp_path / "sub.yaml").write_text(SUB)
    (tmp_path / "other.yaml").write_text(TOP.replace("value: 1.0", "value: 3.0"))
    (tmp_path / "top.yaml").write_text(TOP)
    changes = edit_and_save(tmp_path / "top.yaml", [{"op": "delete_block", "name": "s/v", "others": "update"}])
    wire = "  s: {type: Subsystem, diagram: sub.yaml, inputs: {u: c, v: c}}"
    assert changes == {tmp_path / "sub.yaml": (["  v: {type: Inport}"], []),
                       tmp_path / "top.yaml": ([wire], [wire.replace(", v: c", "")]),
                       tmp_path / "other.yaml": ([wire], [wire.replace(", v: c", "")])}
    runs(tmp_path / "other.yaml", tmp_path)


def test_others_leave_deletes_here_only_and_says_which_files_it_left(shipped, capsys):
    edits = shipped.parent / "edits.json"
    edits.write_text(json.dumps([dict(DELETE_Z_D, others="leave")]))
    sensors = (shipped / "quad_fl_sensors.yaml").read_text()
    assert main(["edit", str(shipped / "quad_fl.yaml"), "--apply", str(edits)]) == 0
    err = capsys.readouterr().err
    assert "note: left as they are, referring to 'controller/z_d', which is deleted: " in err
    assert all(str(shipped / name) in err for name in OTHER_TOPS)
    assert (shipped / "quad_fl_sensors.yaml").read_text() == sensors
    assert main(["validate", str(shipped / "quad_fl.yaml")]) == 0
    assert main(["validate", str(shipped / "quad_fl_sensors.yaml")]) == 2   # broken, as it was told


def test_a_bad_others_value_on_a_delete_is_refused(shipped):
    with pytest.raises(DiagramError, match="op 1 \\(delete_block\\): 'others' must be one of refuse, update, "
                                           "leave, not 'all'"):
        apply(Workspace(shipped / "quad_fl.yaml"), [dict(DELETE_Z_D, others="all")])
