"""A subsystem file used by two subsystem blocks: a rename or a delete inside it, made through either path,
follows the references above both."""
from __future__ import annotations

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
