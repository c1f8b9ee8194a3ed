"""The 'plots:' and 'metrics:' sections edited by set ops: each change is the minimal diff
(asserted on difflib's output), the result validates and runs; a bad path is refused with a
hint, and a value the engine refuses (a column not recorded) is its located message."""
from __future__ import annotations

import json

import pytest

from blockrun.engine.app.edit import Workspace, apply
from blockrun.engine.base.errors import DiagramError

from .conftest import edit_and_save, runs
from .test_server import edit_server, quad  # noqa: F401  (fixtures)


def test_a_metric_added_then_changed_then_removed(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    added = edit_and_save(top, [{"op": "set", "path": "metrics.rms_z", "value": "rms(z - z_d)"}])
    assert added == {top: ([], ["metrics:", "  rms_z: rms(z - z_d)"])}
    assert top.read_text().index("metrics:") > top.read_text().index("plots:")   # the format's key order
    runs(top, tmp_path, "0.5")
    info = json.loads((tmp_path / "out" / "run.json").read_text())
    assert "rms_z" in info["metrics"]
    assert edit_and_save(top, [{"op": "set", "path": "metrics.rms_z", "value": "max(z)"}]) == {
        top: (["  rms_z: rms(z - z_d)"], ["  rms_z: max(z)"])}
    assert edit_and_save(top, [{"op": "set", "path": "metrics.rms_z", "value": None}]) == {
        top: (["metrics:", "  rms_z: max(z)"], [])}


def test_one_metric_of_several_changes_in_its_line_and_keeps_the_comments(shipped):
    flip = shipped / "quad_flip.yaml"
    changes = edit_and_save(flip, [{"op": "set", "path": "metrics.altitude_lost", "value": "z0 - min(z) + 0"},
                                   {"op": "set", "path": "metrics.max_tilt_deg", "value": None}])
    assert changes == {flip: (["  max_tilt_deg: max(tilt) * 180 / pi",
                               "  altitude_lost: z0 - min(z)      # below the hover height [m]"],
                              ["  altitude_lost: z0 - min(z) + 0  # below the hover height [m]"])}


def test_a_panel_s_signals_title_and_a_new_panel_are_one_line_each(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [
        {"op": "set", "path": "plots.position.panels.1.signals", "value": ["x", "y", "z"]},
        {"op": "set", "path": "plots.position.title", "value": "where it is"},
        {"op": "set", "path": "plots.position.panels.2", "value": {"signals": ["psi"], "unit": "deg"}},
        {"op": "set", "path": "plots.attitude.panels.0.label", "value": "roll"}])
    assert changes == {top: (["    title: position and set points",
                              "      - {signals: [x, y], label: horizontal position, unit: m}",
                              "      - {signals: [phi], commanded: [phi_d], label: phi (about X_B), unit: deg}"],
                             ["    title: where it is",
                              "      - {signals: [x, y, z], label: horizontal position, unit: m}",
                              "      - {signals: [psi], unit: deg}",
                              "      - {signals: [phi], commanded: [phi_d], label: roll, unit: deg}"])}
    runs(top, tmp_path)


def test_a_figure_added_by_name_and_one_removed_with_its_lines(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [
        {"op": "set", "path": "plots.speeds", "value": {"title": "rotor 1", "panels": [{"signals": ["omega1"],
                                                                                         "unit": "rad/s"}]}},
        {"op": "set", "path": "plots.top_view", "value": None},
        {"op": "set", "path": "plots.1.title", "value": None}])      # plots.N: the N-th figure, 'attitude'
    removed, added = changes[top]
    assert added == ["  speeds: {title: rotor 1, panels: [{signals: [omega1], unit: rad/s}]}"]
    assert removed == ["    title: attitude and desired angles", "  top_view:", "    title: top view of the horizontal path",
                       "    kind: xy", "    x: x", "    y: y", "    unit: m"]
    runs(top, tmp_path)


def test_the_last_trace_removed_takes_its_panel_then_a_commanded_list(shipped):
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [{"op": "set", "path": "plots.position.panels.0.commanded", "value": None},
                                  {"op": "set", "path": "plots.position.panels.1", "value": None}])
    assert changes == {top: (["      - {signals: [z], commanded: [z_d], label: altitude z, unit: m}",
                              "      - {signals: [x, y], label: horizontal position, unit: m}"],
                             ["      - {signals: [z], label: altitude z, unit: m}"])}


def test_a_column_the_record_does_not_have_is_the_engines_located_message(shipped):
    for op, message in [({"op": "set", "path": "metrics.m", "value": "max(nope)"}, "'nope' is not a 'record' column"),
                        ({"op": "set", "path": "plots.position.panels.1.signals", "value": ["x", "zz"]},
                         "'zz' is not a 'record' column")]:
        result = apply(Workspace(shipped / "quad_fl.yaml"), [op])
        assert result.error is not None and message in result.error.message, result.error
        assert result.error.loc.line > 110


@pytest.mark.parametrize("path, value, message", [
    ("plots.position.colour", "red", "a figure has no 'colour'"),
    ("plots.position.panels.x", "z", "panels are counted, 0 first, not 'x'"),
    ("plots.position.panels.0.signal", ["z"], "a panel has no 'signal'"),
    ("plots.position.panels.5", {"signals": ["z"]}, "'5' is not an index from 0 to 2"),
    ("plots.9.title", "t", "there are 6 figures"),
    ("metrics.a.b", "max(z)", "write metrics.NAME"),
    ("metrics.m", 3, "a metric is an expression string"),
    ("metrics.none_yet", None, "is not set, so there is nothing to remove"),
    ("controller/metrics.m", "max(z)", "'metrics' is the top diagram's"),
])
def test_a_bad_plots_or_metrics_path_is_refused_with_a_hint(shipped, path, value, message):
    ws = Workspace(shipped / "quad_fl.yaml")
    with pytest.raises(DiagramError) as info:
        apply(ws, [{"op": "set", "path": path, "value": value}])
    assert message in info.value.message and info.value.hint and ws.changed() == []


def test_the_pages_model_has_the_plots_and_metrics_as_written(edit_server, quad):  # noqa: F811
    s = edit_server(quad)
    r = s.apply([{"op": "set", "path": "metrics.rms_z", "value": "rms(z - z_d)"}])
    model = r["model"]
    assert model["metrics"] == {"rms_z": "rms(z - z_d)"}
    assert model["plots"][0] == {"name": "position", "kind": "time", "title": "position and set points", "panels": [
        {"signals": ["z"], "commanded": ["z_d"], "label": "altitude z", "unit": "m"},
        {"signals": ["x", "y"], "label": "horizontal position", "unit": "m"}]}
    assert model["plots"][4] == {"name": "top_view", "kind": "xy", "title": "top view of the horizontal path",
                                 "x": "x", "y": "y", "unit": "m", "panels": []}
    inner = s.model("controller")["model"]
    assert inner["plots"] == [] and inner["metrics"] == {}
