"""The 'record:' list edited by ops: record_add, record_remove, record_move give the minimal
diff (asserted on difflib's output) in each way 'record' is written, keep comments, and the
result validates and runs; bad ones are refused with a hint."""
from __future__ import annotations

import pytest

from blockrun.engine.app.edit import Workspace, apply
from blockrun.engine.base.errors import DiagramError

from .conftest import edit_and_save, runs

LISTED = """\
blockrun: 1
name: listed
blocks:
  src: {type: Constant, value: 1.0}
  g: {type: Gain, gain: 2, inputs: [src]}
record:
  - g          # the output
  - src.out
plots:
  p:
    panels:
      - {signals: [g, src.out], unit: m}
"""

NOTHING_RECORDED = """\
blockrun: 1
name: quiet
blocks:
  src: {type: Constant, value: 1.0}
layout:
  src: [10, 10]
"""


def test_record_add_appends_a_line_or_puts_it_before_a_column(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [{"op": "record_add", "signal": "quad.position", "as": "p", "unit": "m"},
                                  {"op": "record_add", "signal": "vel.out1", "as": "vx_first", "to": 0}])
    assert changes == {top: ([], ["  vx_first: vel.out1", "  p: {signal: quad.position, unit: m}"])}
    lines = top.read_text().splitlines()
    assert lines[lines.index("record:") + 1] == "  vx_first: vel.out1"
    assert lines[lines.index("  p: {signal: quad.position, unit: m}") - 1].startswith("  theta_d:")
    runs(top, tmp_path)


def test_record_remove_takes_the_plots_of_the_column_along(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [{"op": "record_remove", "column": "u1"}])
    removed, added = changes[top]
    assert removed == ['  u1: {signal: u.out1, unit: "-"}       # normalized voltage, eq. (18)',
                       '      - {signals: [u1, u2, u3, u4], label: normalized voltage U, unit: "-"}']
    assert added == ['      - {signals: [u2, u3, u4], label: normalized voltage U, unit: "-"}']  # the panel stays
    runs(top, tmp_path)


def test_record_move_is_its_line_cut_and_put_back_with_its_comment(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [{"op": "record_move", "column": "u1", "to": 0},
                                  {"op": "record_move", "column": "x", "to": 20}])
    line_u1 = '  u1: {signal: u.out1, unit: "-"}       # normalized voltage, eq. (18)'
    removed, added = changes[top]
    assert sorted(removed) == sorted(added) == sorted([line_u1, "  x: pos.out1"])
    lines = top.read_text().splitlines()
    at = lines.index("record:")
    assert lines[at + 1] == line_u1 and lines[at + 2] == "  y: pos.out2" and lines[at + 21] == "  x: pos.out1"
    assert lines[at + 22] == "plots:                    # blockrun quad_fl.yaml --plot, or blockrun plot out/quad_fl"
    runs(top, tmp_path)


def test_a_record_written_as_a_list(tmp_path):
    path = tmp_path / "listed.yaml"
    path.write_text(LISTED)
    changes = edit_and_save(path, [{"op": "record_add", "signal": "g.out", "to": 1},
                                   {"op": "record_move", "column": "src.out", "to": 0},
                                   {"op": "record_remove", "column": "g"}])
    assert changes == {path: (["  - g          # the output", "      - {signals: [g, src.out], unit: m}"],
                              ["  - g.out", "      - {signals: [src.out], unit: m}"])}
    assert path.read_text().splitlines()[5:8] == ["record:", "  - src.out", "  - g.out"]
    runs(path, tmp_path)


def test_flow_records_are_edited_in_their_line(mass_spring, tmp_path):
    text = mass_spring.read_text().replace("record:\n  x: x\n  v: v.out\n", "record: {x: x, v: v.out}\n")
    mass_spring.write_text(text)
    changes = edit_and_save(mass_spring, [{"op": "record_add", "signal": "acc", "as": "a", "to": 1},
                                          {"op": "record_move", "column": "v", "to": 0}])
    assert changes == {mass_spring: (["record: {x: x, v: v.out}"], ["record: {v: v.out, x: x, a: acc}"])}
    runs(mass_spring, tmp_path)


def test_the_first_recorded_signal_adds_the_section_where_the_format_puts_it(tmp_path):
    path = tmp_path / "quiet.yaml"
    path.write_text(NOTHING_RECORDED)
    changes = edit_and_save(path, [{"op": "record_add", "signal": "src", "as": "s"}])
    assert changes == {path: ([], ["record:", "  s: src"])}
    assert path.read_text().splitlines()[4:7] == ["record:", "  s: src", "layout:"]
    edit_and_save(path, [{"op": "record_remove", "column": "s"}])
    assert path.read_text() == NOTHING_RECORDED
    runs(path, tmp_path)


@pytest.mark.parametrize("op, message, hint", [
    ({"op": "record_add", "signal": "x", "as": "v"}, "the record already has a column 'v'", "with 'as'"),
    ({"op": "record_add", "signal": "x", "as": "time"}, "is the name of the time column", ""),
    ({"op": "record_add", "signal": "x", "as": "a b"}, "record column name 'a b'", ""),
    ({"op": "record_add", "signal": "x-1"}, "'signal' must be a signal reference", ""),
    ({"op": "record_add", "signal": "acc", "to": 9}, "'to' must be a position from 0 to 2", ""),
    ({"op": "record_remove", "column": "vv"}, "no record column 'vv'", "did you mean 'v'?"),
    ({"op": "record_move", "column": "x", "to": 2}, "'to' must be a position from 0 to 1", ""),
    ({"op": "record_move", "column": "x"}, "missing field 'to'", "a record_move op has: column, to"),
])
def test_bad_record_ops_are_refused_with_a_hint(mass_spring, op, message, hint):
    ws = Workspace(mass_spring)
    with pytest.raises(DiagramError) as err:
        apply(ws, [op])
    assert message in err.value.message and hint in err.value.hint
    assert not ws.changed()


def test_a_list_record_cannot_name_a_column_differently(tmp_path):
    path = tmp_path / "listed.yaml"
    path.write_text(LISTED)
    with pytest.raises(DiagramError, match="the record is a list of signals"):
        apply(Workspace(path), [{"op": "record_add", "signal": "g.out", "as": "gain_out"}])


def test_recording_a_signal_that_is_not_there_does_not_validate(mass_spring):
    ws = Workspace(mass_spring)
    result = apply(ws, [{"op": "record_add", "signal": "kx.nope", "as": "k"}])
    assert result.error is not None and "nope" in result.error.format()


COMMENTED_RECORD = """\
blockrun: 1
name: commented
blocks:
  src: {type: Constant, value: 1.0}
  g: {type: Gain, gain: 2, inputs: [src]}
record:
  - g
  # the source, for reference
  - src.out
"""


@pytest.mark.parametrize("record, added", [
    (COMMENTED_RECORD, "  - g.out\n  # the source, for reference\n  - src.out\n"),
    (COMMENTED_RECORD.replace("  - g\n", "  g: g\n").replace("  - src.out", "  src: src.out"),
     "  g.out: g.out\n  # the source, for reference\n  src: src.out\n"),
])
def test_a_column_put_before_a_commented_one_goes_above_its_comment_line(tmp_path, record, added):
    path = tmp_path / "commented.yaml"
    path.write_text(record)
    changes = edit_and_save(path, [{"op": "record_add", "signal": "g.out", "to": 1}])
    assert changes[path][0] == [] and len(changes[path][1]) == 1 and path.read_text().endswith(added)
