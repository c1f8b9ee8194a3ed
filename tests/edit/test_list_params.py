"""A list parameter is edited element by element: a changed element is replaced where it
stands (a comment after it keeps its column), rows past the end are appended as lines of their
own, rows past the new end go with their lines; comments on the rows not edited stay."""
from __future__ import annotations

from blockrun.engine.app.edit import Workspace, apply

from .conftest import edit_and_save, runs

ROWS = [[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.5, 0.0, 0.0], [3.0, 0.0, 0.0, 0.0, 0.0],
        [6.0, -1.0, 0.0, 0.0, 0.0], [9.0, 0.0, 0.0, 0.0, 0.0], [12.0, 0.0, 0.0, 0.0, 1.0],
        [15.0, 0.0, 0.0, 0.0, 0.0]]

FLOW = """\
blockrun: 1
name: flow_list
params:
  v: [1.0, 2.0,    # the first two
      3.0]
blocks:
  c: {type: Constant, value: [1.0, 2.0, 3.0]}    # a vector
  s: {type: Constant, value: v}
record: [c, s]
"""


def _script(rows: list) -> str:
    return "[" + ", ".join("[" + ", ".join(map(str, r)) + "]" for r in rows) + "]"


def test_one_element_of_the_joystick_script_is_a_one_element_diff(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    rows = [list(r) for r in ROWS]
    rows[1][2] = 0.75
    changes = edit_and_save(top, [{"op": "set", "path": "blocks.joystick.script", "value": _script(rows)}])
    assert changes == {top: (["      - [1.0,  0.0, 0.5, 0.0, 0.0]     # climb at 0.5 m/s for 2 s: z_d = 1 m"],
                             ["      - [1.0,  0.0, 0.75, 0.0, 0.0]    # climb at 0.5 m/s for 2 s: z_d = 1 m"])}
    runs(top, tmp_path)


def test_rows_added_and_removed_at_the_end_are_their_own_lines(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    longer = edit_and_save(top, [{"op": "set", "path": "blocks.joystick.script",
                                  "value": _script(ROWS + [[20.0, 0.0, 0.0, "deg(1)", 0.0]])}])
    assert longer == {top: ([], ["      - [20.0, 0.0, 0.0, deg(1), 0.0]"])}
    shorter = edit_and_save(top, [{"op": "set", "path": "blocks.joystick.script", "value": _script(ROWS[:5])}])
    assert shorter == {top: (["      - [12.0, 0.0, 0.0, 0.0, 1.0]     # right stick forward: phi_d = 30 deg",
                              "      - [15.0, 0.0, 0.0, 0.0, 0.0]     # released: position hold",
                              "      - [20.0, 0.0, 0.0, deg(1), 0.0]"], [])}
    runs(top, tmp_path)


def test_flow_lists_change_in_their_element_and_keep_a_comment_inside(tmp_path):
    path = tmp_path / "flow.yaml"
    path.write_text(FLOW)
    changes = edit_and_save(path, [{"op": "set", "path": "blocks.c.value", "value": "[1.0, 2.5, 3.0, 4.0]"},
                                   {"op": "set", "path": "params.v", "value": [1.0, 2.0, "pi"]}])
    assert changes == {path: (["      3.0]", "  c: {type: Constant, value: [1.0, 2.0, 3.0]}    # a vector"],
                              ["      pi]", "  c: {type: Constant, value: [1.0, 2.5, 3.0, 4.0]}  # a vector"])}
    assert "  v: [1.0, 2.0,    # the first two\n" in path.read_text()
    runs(path, tmp_path)


def test_a_list_set_to_the_same_values_keeps_its_text(shipped):
    ws = Workspace(shipped / "quad_fl.yaml")
    assert apply(ws, [{"op": "set", "path": "blocks.joystick.script", "value": _script(ROWS)}]).changed == []


def test_a_list_replaced_by_a_scalar_is_written_whole(tmp_path):
    path = tmp_path / "flow.yaml"
    path.write_text(FLOW)
    changes = edit_and_save(path, [{"op": "set", "path": "blocks.c.value", "value": "2.0"}])
    assert changes == {path: (["  c: {type: Constant, value: [1.0, 2.0, 3.0]}    # a vector"],
                              ["  c: {type: Constant, value: 2.0}                # a vector"])}


def test_a_row_inserted_in_the_middle_is_one_added_line_and_the_rows_after_keep_their_comments(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    rows = ROWS[:2] + [[2.0, 0.0, 0.25, 0.0, 0.0]] + ROWS[2:]
    changes = edit_and_save(top, [{"op": "set", "path": "blocks.joystick.script", "value": _script(rows)}])
    assert changes == {top: ([], ["      - [2.0, 0.0, 0.25, 0.0, 0.0]"])}
    lines = top.read_text().splitlines()
    at = lines.index("      - [2.0, 0.0, 0.25, 0.0, 0.0]")
    assert lines[at - 1].endswith("# climb at 0.5 m/s for 2 s: z_d = 1 m") and lines[at + 1] == "      - [3.0,  0.0, 0.0, 0.0, 0.0]"
    runs(top, tmp_path)


def test_a_row_removed_and_one_changed_in_the_middle_touch_only_their_lines(shipped):
    top = shipped / "quad_fl.yaml"
    rows = [list(r) for r in ROWS[:2] + ROWS[3:]]
    rows[4][4] = 0.5   # the 12 s row, now the fifth
    changes = edit_and_save(top, [{"op": "set", "path": "blocks.joystick.script", "value": _script(rows)}])
    assert changes == {top: (["      - [3.0,  0.0, 0.0, 0.0, 0.0]",
                              "      - [12.0, 0.0, 0.0, 0.0, 1.0]     # right stick forward: phi_d = 30 deg"],
                             ["      - [12.0, 0.0, 0.0, 0.0, 0.5]     # right stick forward: phi_d = 30 deg"])}


COMMENTED = """\
blockrun: 1
name: commented
params:
  v:
    - 1.0     # first
    # the second one is the gain
    - 2.0
    - 3.0     # third
blocks:
  c: {type: Constant, value: [1.0, 2.0, 3.0]}
record: [c]
"""


def test_an_element_inserted_before_a_commented_one_goes_above_its_comment_line(tmp_path):
    path = tmp_path / "commented.yaml"
    path.write_text(COMMENTED)
    changes = edit_and_save(path, [{"op": "set", "path": "params.v", "value": "[1.0, 1.5, 2.0, 3.0]"},
                                   {"op": "set", "path": "blocks.c.value", "value": "[0.5, 1.0, 3.0]"}])
    assert changes == {path: (["  c: {type: Constant, value: [1.0, 2.0, 3.0]}"],
                              ["    - 1.5", "  c: {type: Constant, value: [0.5, 1.0, 3.0]}"])}
    assert "    - 1.0     # first\n    - 1.5\n    # the second one is the gain\n    - 2.0\n" in path.read_text()
