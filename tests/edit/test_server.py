"""The editor page's server (engine/app/live/editor.py): the level models of quad_fl, ops through
`apply`, save and its refusals, undo/redo, the guard; served for real by uvicorn in a thread on
a free port (stopped in teardown), asked with urllib (every wait bounded)."""
from __future__ import annotations

import json
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from blockrun.engine.app.cli import main
from blockrun.engine.app.edit.autolayout import layered_layout

TIMEOUT_S = 30


class EditServer:
    def __init__(self, path: Path, host: str = "127.0.0.1") -> None:
        from blockrun.engine.app.live.editor import EditSession, make_app
        from blockrun.engine.app.live.server import Guard, LocalServer
        self.session = EditSession(path)
        self.guard = Guard(host)
        self.server = LocalServer(make_app(self.session, self.guard), host=host, port=0, token=self.guard.token)
        self.server.start()
        assert self.server.wait_started(10)
        self.base = f"http://127.0.0.1:{self.server.port}/"

    def request(self, path: str, body: dict | None = None, headers: dict | None = None, token: bool = True) -> dict:
        query = f"?token={self.guard.token}" if token and self.guard.token else ""
        sep = "&" if "?" in path and query else ""
        url = self.base + (path + sep + query[1:] if "?" in path else path + query)
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json", **(headers or {})})
        with urllib.request.urlopen(req, timeout=TIMEOUT_S) as r:
            return json.loads(r.read())

    def model(self, level: str = "") -> dict:
        return self.request(f"api/model?level={level}")

    def apply(self, ops: list, **extra) -> dict:
        return self.request("api/apply", {"ops": ops, **extra})

    def stop(self) -> None:
        self.server.stop()
        self.session.close()


@pytest.fixture
def edit_server():
    servers = []

    def make(path: Path, **kw) -> EditServer:
        s = EditServer(path, **kw)
        servers.append(s)
        return s
    yield make
    for s in servers:
        s.stop()


@pytest.fixture
def quad(shipped: Path) -> Path:
    return shipped / "quad_fl.yaml"


def _block(model: dict, name: str) -> dict:
    return next(b for b in model["model"]["blocks"] if b["name"] == name)


def test_the_top_level_of_quad_fl_has_every_block_its_ports_typed_and_its_wires(edit_server, quad):
    from blockrun.engine import load
    m = edit_server(quad).model()
    assert [b["name"] for b in m["model"]["blocks"]] == list(load(quad).blocks)
    assert m["state"]["valid"] and m["model"]["errors"] == [] and m["crumbs"] == [{"name": "top", "level": ""}]
    ctrl = _block(m, "controller")
    assert ctrl["subsystem"] and ctrl["params"]["diagram"] == "quad_fl/controller.yaml"
    assert ctrl["params"]["params"]["k1_z"] == "k1_z"   # as written, not evaluated
    position = next(p for p in ctrl["inputs"] if p["name"] == "position")
    assert position == {"name": "position", "wired": True, "dtype": "float", "shape": [3], "unit": "m"}
    assert [p["name"] for p in ctrl["outputs"]][:2] == ["u", "omega_star"]
    script = _block(m, "joystick")["params"]["script"]   # a block list, shown as the flow list `set` takes
    assert script.startswith("[[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.5, 0.0, 0.0],") and "#" not in script
    motor = _block(m, "motor1")
    assert motor["params"]["initial"] == "omega0" and motor["outputs"][0]["unit"] == "rad/s"
    assert {"name": "initial", "kind": "expr"}.items() <= next(f for f in motor["fields"] if f["name"] == "initial").items()
    wires = {(w["from"], w["from_port"], w["to"], w["to_port"]) for w in m["model"]["wires"]}
    assert ("controller", "u", "u", "in") in wires and ("quad", "position", "position_sensor", "position") in wires
    feedback = [w for w in m["model"]["wires"] if w.get("feedback")]
    assert feedback and all(w["to"] == "controller" for w in feedback)  # the sensors close the loop
    # no layout: section, so every block is placed by the layered layout, left to right by flow
    assert not any(b["placed"] for b in m["model"]["blocks"])
    assert _block(m, "joystick")["x"] < ctrl["x"] < _block(m, "u")["x"] < motor["x"] < _block(m, "quad")["x"]


def test_the_controller_and_vertical_levels(edit_server, quad):
    s = edit_server(quad)
    m = s.model("controller")
    assert m["model"]["file"].endswith("quad_fl/controller.yaml")
    assert [c["name"] for c in m["crumbs"]] == ["top", "controller"]
    vertical = _block(m, "vertical")
    assert vertical["subsystem"] and [p["name"] for p in vertical["outputs"]] == ["thrust", "a3_star"]
    assert _block(m, "position")["outputs"][0]["shape"] == [3]
    v = s.model("controller/vertical")
    assert v["model"]["params"]["k1_z"] == "2.0"
    p_z = _block(v, "p_z")
    assert p_z["params"] == {"gain": "k1_z"} and p_z["inputs"][0]["name"] == "in"
    outports = [b for b in v["model"]["blocks"] if b["type"] == "Outport"]
    assert min(b["x"] for b in outports) > max(b["x"] for b in v["model"]["blocks"] if b["type"] != "Outport")
    gone = s.model("nosuch")   # a level that is not there (a stale URL): the top, saying why
    assert gone["model"]["chain"] == [] and "no block 'nosuch'" in gone["note"]


def test_set_save_is_a_one_line_diff_and_undo_restores_the_text(edit_server, quad, tmp_path):
    vertical = quad.parent / "quad_fl" / "vertical.yaml"
    before = vertical.read_text()
    s = edit_server(quad)
    r = s.apply([{"op": "set", "path": "controller/vertical/params.k1_z", "value": "3.0"}], level="controller/vertical")
    assert r["changed"] == [str(vertical)] and r["model"]["params"]["k1_z"] == "3.0"
    assert r["state"]["valid"] and r["state"]["can_undo"] and r["state"]["unsaved"] == [str(vertical)]
    assert vertical.read_text() == before                      # nothing written before Save
    saved = s.request("api/save", {})
    assert saved["saved"] == [str(vertical)] and saved["state"]["unsaved"] == []
    after = vertical.read_text()
    diff = [(a, b) for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(before.splitlines()) == len(after.splitlines()) and len(diff) == 1 and "k1_z: 3.0" in diff[0][1]
    assert main(["validate", str(quad)]) == 0
    undone = s.request("api/undo", {})
    assert undone["done"] and undone["state"]["can_redo"] and not undone["state"]["can_undo"]
    s.request("api/save", {})
    assert vertical.read_text() == before
    redone = s.request("api/redo", {"level": "controller/vertical"})
    assert redone["model"]["params"]["k1_z"] == "3.0"


def test_move_goes_into_layout_and_is_kept(edit_server, quad):
    s = edit_server(quad)
    r = s.apply([{"op": "move", "name": "quad", "x": 700, "y": 40}])
    b = _block(r, "quad")
    assert (b["x"], b["y"], b["placed"]) == (700, 40, True)
    s.request("api/save", {})
    assert quad.read_text().endswith("layout:\n  quad: [700, 40]\n")


def test_a_wire_between_incompatible_ports_is_refused_with_the_engines_message(edit_server, quad):
    s = edit_server(quad)
    text = quad.read_text()
    # the rotor speeds (a 4-vector) into the controller's position input (a 3-vector)
    wire = [{"op": "connect", "from": "rotor_speeds", "to": "controller.position"}]
    r = s.apply(wire, refuse_invalid=True)
    assert "error: controller.pos.in: in is a vector of 4, which does not split into 3" in r["refused"]
    assert r["state"]["valid"] and not r["state"]["can_undo"] and r["state"]["unsaved"] == []
    # without refuse_invalid the edit stays, the diagram is invalid, and its error names the block
    r = s.apply(wire)
    assert not r["state"]["valid"]
    errors = r["model"]["errors"]
    assert errors[0]["block"] == "controller" and errors[0]["text"] == r["state"]["error"]
    assert s.model("controller")["model"]["errors"][0]["block"] == "pos"
    refused = s.request("api/save", {})
    assert refused["refused"] == "invalid" and quad.read_text() == text
    forced = s.request("api/save", {"allow_invalid": True})
    assert forced["saved"] == [str(quad)] and main(["validate", str(quad)]) == 2


def test_a_bad_op_is_refused_with_its_message_and_changes_nothing(edit_server, quad):
    s = edit_server(quad)
    r = s.apply([{"op": "connect", "from": "u.out1", "to": "motor1.x"}])
    assert "op 1 (connect): no input port 'x' on block 'motor1'" in r["refused"]
    assert not r["state"]["can_undo"] and r["state"]["unsaved"] == []


def test_save_is_refused_when_the_file_changed_on_disk_and_reload_reopens(edit_server, quad):
    s = edit_server(quad)
    s.apply([{"op": "set", "path": "params.k1_z", "value": "3.0"}])
    quad.write_text(quad.read_text() + "# changed by someone else\n")
    r = s.request("api/save", {})
    assert r["refused"] == "changed_on_disk" and "changed on disk" in r["message"] and r["saved"] == []
    assert quad.read_text().endswith("# changed by someone else\n") and "k1_z: 2.0" in quad.read_text()
    reloaded = s.request("api/reload", {})
    assert reloaded["state"]["unsaved"] == [] and not reloaded["state"]["can_undo"]


def test_the_guard_a_token_when_exposed_and_no_cross_origin_post(edit_server, quad):
    s = edit_server(quad, host="0.0.0.0")
    assert s.guard.token
    with pytest.raises(urllib.error.HTTPError) as no_token:
        s.request("api/model", token=False)
    assert no_token.value.code == 403
    assert s.model()["state"]["valid"]
    with pytest.raises(urllib.error.HTTPError) as cross:
        s.request("api/apply", {"ops": [{"op": "move", "name": "quad", "x": 1, "y": 1}]},
                  headers={"Origin": "http://evil.example"})
    assert cross.value.code == 403 and s.session.ws.changed() == []


def test_layered_layout_puts_blocks_in_the_column_of_their_longest_path():
    heights = {n: 40 for n in "abcd"}
    pos = layered_layout(list("abcd"), [("a", "b"), ("b", "c"), ("a", "c"), ("c", "b"), ("c", "d")], heights)
    xs = {n: p[0] for n, p in pos.items()}
    assert xs["a"] < xs["b"] < xs["c"] < xs["d"]   # the feedback wire c -> b is left out


BROKEN = """blockrun: 1
name: broken
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  a: {type: Constant, value: [1.0, 2.0, 3.0]}
  b: {type: Constant, value: [1.0, 2.0]}
  s: {type: Sum, signs: "++", inputs: [a, b]}
  sub:
    type: Subsystem
    diagram:
      blockrun: 1
      blocks:
        x: {type: Inport}
        g: {type: Gain, gain: 2.0, inputs: [x]}
        y: {type: Outport, inputs: [g]}
    inputs: [s]
"""


def test_a_diagram_that_does_not_compile_opens_with_its_error_on_the_block(edit_server, tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text(BROKEN)
    s = edit_server(path)
    m = s.model()
    assert not m["state"]["valid"] and m["model"]["errors"][0]["block"] == "s"
    assert m["model"]["errors"][0]["text"].startswith(f"{path}:7:")
    assert _block(m, "s")["inputs"][0] == {"name": "in1", "wired": True}   # no types without a plan
    inner = s.model("sub")   # an inline subsystem: its level lives in the parent's file
    assert inner["model"]["file"] == str(path) and [b["name"] for b in inner["model"]["blocks"]] == ["x", "g", "y"]
    fixed = s.apply([{"op": "set", "path": "blocks.b.value", "value": "[1.0, 2.0, 4.0]"}])
    assert fixed["state"]["valid"] and fixed["model"]["errors"] == []
    assert _block(fixed, "s")["outputs"][0] == {"name": "out", "dtype": "float", "shape": [3], "unit": ""}


def test_a_file_that_does_not_load_is_served_as_its_error_alone(edit_server, tmp_path):
    path = tmp_path / "typo.yaml"
    path.write_text("blockrun: 1\nname: typo\nblocks:\n  g: {type: Gainn}\n")
    m = edit_server(path).model()
    assert m["model"] is None and not m["state"]["valid"]
    assert m["state"]["error"].startswith(f"{path}:4:") and "Gain" in m["state"]["error"]


def test_the_palette_lists_every_registered_block_by_family(edit_server, quad):
    from blockrun.engine.model import registry
    rows = edit_server(quad).request("api/palette")["blocks"]
    assert sorted(r["type"] for r in rows) == sorted(registry.all_types())
    assert rows == sorted(rows, key=lambda r: (r["family"], r["type"]))
    gain = next(r for r in rows if r["type"] == "Gain")
    assert gain["family"] == "arithmetic" and gain["summary"]


def test_a_save_that_cannot_write_is_refused_and_the_edits_stay(edit_server, quad, monkeypatch):
    import errno
    from blockrun.engine.app.live import editor

    def full_disk(ws, allow_invalid=False):
        raise OSError(errno.ENOSPC, "No space left on device", str(quad))
    s = edit_server(quad)
    s.apply([{"op": "set", "path": "params.k1_z", "value": "3.0"}])
    monkeypatch.setattr(editor, "save", full_disk)
    r = s.request("api/save", {})
    assert r["refused"] == "write_failed" and r["message"] == f"cannot save: No space left on device ({quad})"
    assert r["state"]["unsaved"] == [str(quad)] and "k1_z: 2.0" in quad.read_text()
