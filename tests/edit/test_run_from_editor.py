"""Run from the editor (POST /api/run): the diagram as edited runs through blockrun run's runner
into out/<name>/, and the answer carries its plots (PNG) or its record signals; a runtime
fault is the engine's located message; an invalid diagram does not run; Stop and the time
limit stop it. Fly (POST /api/fly) starts `blockrun fly` on the saved file (a subprocess,
stopped with the session) or says what to run. GET /api/reference is a block's reference text."""
from __future__ import annotations

import base64
import urllib.request

import pytest

from blockrun.engine.app.docs import block_reference
from blockrun.engine.app.live.editor_run import run_diagram
from blockrun.engine.model import registry

from .test_server import edit_server, quad  # noqa: F401  (fixtures)

FAULT = """\
blockrun: 1
name: fault_at
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  clk:  {type: Clock}
  neg:  {type: Gain, gain: -1.0, inputs: [clk]}
  left: {type: Bias, bias: 0.5, inputs: [neg]}
  root: {type: Sqrt, inputs: [left]}
record: {root: root}
"""


def test_run_shows_the_plots_of_quad_fl_as_edited(edit_server, quad, tmp_path, monkeypatch):  # noqa: F811
    monkeypatch.chdir(tmp_path)
    s = edit_server(quad)
    s.apply([{"op": "set", "path": "simulation.t_end", "value": "2.0"}])   # unsaved: the run takes it
    r = s.request("api/run", {})["run"]
    assert r["status"] == "ok" and r["message"] == "" and r["t_final"] == 2.0 and r["steps"] == 2000
    names = [f["name"] for f in r["figures"]]
    assert names == ["position", "attitude", "rotor_speeds", "voltages", "top_view", "trajectory"]
    png = base64.b64decode(r["figures"][0]["png"].split(",", 1)[1])
    assert png.startswith(b"\x89PNG") and r["charts"] == []
    out = tmp_path / "out" / "quad_fl"
    assert r["out"] == "out/quad_fl" and (out / "signals.csv").is_file() and (out / "position.png").is_file()
    assert "2.0" in (out / "run.json").read_text()


def test_without_plots_the_record_signals_come_as_charts(edit_server, mass_spring, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = edit_server(mass_spring).request("api/run", {})["run"]
    assert r["status"] == "ok" and r["figures"] == []
    assert [c["column"] for c in r["charts"]] == ["x", "v"]
    x = r["charts"][0]
    assert len(x["time"]) <= 800 and x["time"][0] == 0.0 and x["time"][-1] == 10.0 and x["values"][0][0] == 1.0


def test_a_runtime_fault_is_the_engines_located_message(edit_server, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "fault.yaml"
    path.write_text(FAULT)
    r = edit_server(path).request("api/run", {})["run"]
    assert r["status"] == "failed" and "root" in r["message"] and "t = 0.5" in r["message"]
    assert (tmp_path / "out" / "fault_at" / "run.json").is_file()   # what was recorded so far is kept


def test_an_invalid_diagram_does_not_run(edit_server, mass_spring, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    s = edit_server(mass_spring)
    s.apply([{"op": "disconnect", "to": "kx.in"}])
    r = s.request("api/run", {})["run"]
    assert r["status"] == "invalid" and "kx: input 'in' is not connected" in r["message"] and not (tmp_path / "out").exists()


def test_stop_and_the_time_limit_interrupt_a_run(mass_spring, tmp_path, monkeypatch):
    from blockrun.engine import compile, load
    monkeypatch.chdir(tmp_path)
    d = load(mass_spring)
    plan = compile(d, t_end=100.0)
    stopped = run_diagram(d, plan, str(mass_spring), ["Stop on the editor page"])
    assert stopped["status"] == "interrupted" and stopped["message"] == "interrupted by Stop on the editor page"
    assert stopped["steps"] < plan.n_steps
    timed = run_diagram(d, plan, str(mass_spring), [], limit_s=0.0)
    assert timed["status"] == "interrupted" and "the editor's time limit of 0 s" in timed["message"]


def test_fly_starts_blockrun_fly_on_the_saved_file_and_stops_it_with_the_editor(edit_server, mass_spring,
                                                                                 tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    s = edit_server(mass_spring)
    f = s.request("api/fly", {})["fly"]
    assert f["started"] and f["url"].startswith("http://127.0.0.1:") and f["command"] == f"blockrun fly {mass_spring}"
    with urllib.request.urlopen(f["url"], timeout=30) as page:
        assert page.status == 200 and b"<html" in page.read().lower()
    again = s.request("api/fly", {})["fly"]
    assert again["url"] == f["url"] and not again["started"]       # the same server, pointed to
    s.apply([{"op": "set", "path": "params.w", "value": "3.0"}])
    unsaved = s.request("api/fly", {})["fly"]
    assert unsaved["url"] == "" and "save first" in unsaved["message"] and "blockrun fly" in unsaved["command"]
    proc = s.session.fly.proc
    s.session.close()
    assert proc.returncode == 0 and s.session.fly.proc is None


def test_fly_from_an_exposed_editor_shows_the_command(tmp_path, mass_spring):
    from blockrun.engine.app.live.editor import EditSession
    session = EditSession(mass_spring, exposed=True)
    f = session.open_fly()
    assert f["url"] == "" and "reachable from other machines" in f["message"] and session.fly.proc is None


def test_reference_is_the_text_of_the_docs_pages(edit_server, mass_spring):
    s = edit_server(mass_spring)
    r = s.request("api/reference?type=Gain")
    assert r["text"] == block_reference(registry.get("Gain")) and r["text"].startswith("Gain  (")
    bad = s.request("api/reference?type=Gian")
    assert bad["error"] == "unknown block type 'Gian'" and "Gain" in bad["hint"]


def test_the_run_takes_its_end_time_and_backend_from_the_page(edit_server, mass_spring, tmp_path, monkeypatch):  # noqa: F811
    import json
    monkeypatch.chdir(tmp_path)
    s = edit_server(mass_spring)
    r = s.request("api/run", {"t_end": "1/2", "backend": "interpreted"})["run"]
    assert r["status"] == "ok" and r["t_final"] == 0.5 and r["steps"] == 500
    info = json.loads((tmp_path / "out" / "mass_spring" / "run.json").read_text())
    assert info["backend"] == "interpreted" and info["t_end"] == 0.5
    assert s.request("api/run", {"t_end": "", "backend": "fused"})["run"]["t_final"] == 10.0   # the file's


@pytest.mark.parametrize("choices, message", [
    ({"t_end": "ten"}, "--t-end 'ten' is not a number"),
    ({"t_end": "-1"}, "t_end must be >= 0"),
    ({"backend": "gpu"}, "--backend 'gpu' is not one of fused, auto, interpreted, numba, c"),
])
def test_a_bad_run_setting_is_refused_with_the_clis_words(edit_server, mass_spring, tmp_path, monkeypatch,  # noqa: F811
                                                          choices, message):
    monkeypatch.chdir(tmp_path)
    r = edit_server(mass_spring).request("api/run", choices)["run"]
    assert r["status"] == "refused" and message in r["message"] and not (tmp_path / "out").exists()
