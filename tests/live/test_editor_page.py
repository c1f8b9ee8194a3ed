"""The editor page (``blockrun edit``) in a real browser: headless system Chromium (Playwright)
against the real command in a subprocess, on a copy of the shipped diagrams (never diagrams/
itself). Every wait is bounded; the page's load and validation times are printed (``-s``),
never asserted.

With BLOCKRUN_UPDATE_FIGURES=1 the screenshots are also written to docs/figures/editor.png and
editor-run.png (the pictures of docs/editor.md).
"""
from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import pytest

from blockrun.engine import load
from blockrun.engine.app.cli import main

from .browser_support import ROOT, ServerProcess, wait_for

FIGURES = ROOT / "docs" / "figures"
VIEWPORT = {"width": 1400, "height": 850}
IDLE = "window.blockrun && window.blockrun.editor.idle()"


@pytest.fixture
def editor(tmp_path, browser):
    """(the page, the copied quad_fl.yaml) with ``blockrun edit`` serving it; stopped after."""
    diagrams = Path(shutil.copytree(ROOT / "diagrams", tmp_path / "diagrams"))
    quad = diagrams / "quad_fl.yaml"
    proc = ServerProcess(["edit", "diagrams/quad_fl.yaml"], tmp_path)
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    problems: list[str] = []
    page.on("pageerror", lambda e: problems.append(str(e)))
    try:
        started = time.perf_counter()
        page.goto(proc.url)
        wait_for(page, IDLE, 60)
        print(f"\nquad_fl editor page: loaded and drawn in {(time.perf_counter() - started) * 1000:.0f} ms "
              f"(page's own measure {page.evaluate('window.blockrun.editor.loadMs'):.0f} ms)")
        yield page, quad
    finally:
        context.close()
        code = proc.stop()
    assert problems == []
    assert code == 0, proc.stderr


def open_level(page, block: str, level: str) -> None:
    page.get_by_test_id(f"block-{block}").dblclick()
    wait_for(page, f"window.blockrun.editor.level() === {level!r} && {IDLE}")


def port_centre(page, block: str, port: str) -> tuple[float, float]:
    b = page.locator(f'[data-testid="port-{block}-{port}"] circle').bounding_box()
    return b["x"] + b["width"] / 2, b["y"] + b["height"] / 2


def drag(page, start: tuple[float, float], end: tuple[float, float]) -> None:
    page.mouse.move(*start)
    page.mouse.down()
    page.mouse.move((start[0] + end[0]) / 2, (start[1] + end[1]) / 2, steps=4)
    page.mouse.move(*end, steps=4)
    page.mouse.up()


def save(page) -> None:
    """Click Save and wait until the page says it saved."""
    page.get_by_test_id("save").click()
    wait_for(page, f"window.blockrun.editor.notice().startsWith('saved') && {IDLE}")


def wires_into(page, block: str) -> list[str]:
    return page.evaluate(f"window.blockrun.editor.model().wires.filter(w => w.to === {block!r})"
                         ".map(w => w.ref + ' -> ' + w.to_port)")


def test_every_block_then_controller_then_vertical_k1_z_saved_as_one_line_and_undone(editor):
    page, quad = editor
    for name in load(quad).blocks:
        assert page.get_by_test_id(f"block-{name}").count() == 1, name
    assert page.evaluate("window.blockrun.editor.errors()") == []
    motor = page.get_by_test_id("block-motor1").text_content()  # its key param, not one passed through
    assert "initial: omega0" in motor and "Ms: Ms" not in motor, motor
    if os.environ.get("BLOCKRUN_UPDATE_FIGURES"):
        page.get_by_test_id("block-controller").click()
        page.screenshot(path=str(FIGURES / "editor.png"))
    open_level(page, "controller", "controller")
    open_level(page, "vertical", "controller/vertical")
    assert page.get_by_test_id("block-p_z").count() == 1 and page.get_by_test_id("port-p_z-in").count() == 1
    vertical = quad.parent / "quad_fl" / "vertical.yaml"
    before = vertical.read_text()
    field = page.get_by_test_id("param-k1_z")
    assert field.input_value() == "2.0"
    started = time.perf_counter()
    field.fill("3.0")
    field.press("Enter")
    wait_for(page, f"window.blockrun.editor.state().unsaved.length === 1 && {IDLE}")
    print(f"an edit applied and validated in {(time.perf_counter() - started) * 1000:.0f} ms "
          f"(the engine's compile {page.evaluate('window.blockrun.editor.state().validate_ms')} ms)")
    save(page)
    after = vertical.read_text()
    changed = [(a, b) for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(after.splitlines()) == len(before.splitlines()) and len(changed) == 1
    assert "k1_z: 3.0" in changed[0][1] and "k1_z: 2.0" in changed[0][0]
    assert main(["validate", str(quad)]) == 0
    page.get_by_test_id("canvas").click(position={"x": 5, "y": 5})   # focus off the field: the page's undo
    page.keyboard.press("Control+z")
    wait_for(page, f"window.blockrun.editor.state().can_redo && {IDLE}")
    assert page.get_by_test_id("param-k1_z").input_value() == "2.0"
    save(page)
    assert vertical.read_text() == before
    page.get_by_test_id("crumb-top").click()
    wait_for(page, f"window.blockrun.editor.level() === '' && {IDLE}")
    assert page.get_by_test_id("block-joystick").count() == 1


def test_drag_a_new_wire_and_a_block_then_save(editor):
    page, quad = editor
    drag(page, port_centre(page, "u", "out2"), port_centre(page, "motor1", "voltage"))
    wait_for(page, f"window.blockrun.editor.state().unsaved.length === 1 && {IDLE}")
    assert wires_into(page, "motor1") == ["u.out2 -> voltage"]
    box = page.get_by_test_id("block-joystick").locator("rect").bounding_box()
    drag(page, (box["x"] + 20, box["y"] + 50), (box["x"] + 20, box["y"] + 450))
    wait_for(page, f"window.blockrun.editor.model().blocks[0].placed && {IDLE}")
    assert page.evaluate("window.blockrun.editor.errors()") == []
    save(page)
    text = quad.read_text()
    assert "inputs: [u.out2]}" in text and "\nlayout:\n  joystick: [" in text
    assert main(["validate", str(quad)]) == 0


def test_a_wire_between_incompatible_ports_is_refused_with_the_engines_message(editor):
    page, quad = editor
    text = quad.read_text()
    drag(page, port_centre(page, "rotor_speeds", "out"), port_centre(page, "controller", "position"))
    wait_for(page, f"window.blockrun.editor.notice().includes('error') && {IDLE}")
    message = page.get_by_test_id("notice").inner_text()
    assert "controller.pos.in: in is a vector of 4, which does not split into 3 equal pieces" in message
    assert page.evaluate("window.blockrun.editor.errors()") == []      # refused: the diagram is as it was
    assert page.evaluate("window.blockrun.editor.state().unsaved") == []
    assert "position: position_sensor.position" in quad.read_text() and quad.read_text() == text


def test_rename_delete_and_duplicate_a_block_from_the_page(editor):
    page, quad = editor
    page.get_by_test_id("block-forces").click()
    name = page.get_by_test_id("block-name")
    name.fill("rotor_forces")
    name.press("Enter")
    wait_for(page, f"window.blockrun.editor.model().blocks.some(b => b.name === 'rotor_forces') && {IDLE}")
    assert page.get_by_test_id("block-rotor_forces").count() == 1 and page.get_by_test_id("block-forces").count() == 0
    page.get_by_test_id("block-rotor_forces").click()
    page.keyboard.press("Delete")
    wait_for(page, f"!window.blockrun.editor.model().blocks.some(b => b.name === 'rotor_forces') && {IDLE}")
    assert page.evaluate("window.blockrun.editor.errors()") == []
    page.get_by_test_id("undo").click()
    wait_for(page, f"window.blockrun.editor.model().blocks.some(b => b.name === 'rotor_forces') && {IDLE}")
    page.get_by_test_id("block-motor1").click()
    page.get_by_test_id("duplicate").click()
    wait_for(page, f"window.blockrun.editor.model().blocks.some(b => b.name === 'motor1_copy') && {IDLE}")
    copy = page.evaluate("window.blockrun.editor.model().blocks.find(b => b.name === 'motor1_copy').params")
    assert copy == {"Ms": "Ms", "Omega_idle": "Omega_idle", "tc": "tc", "initial": "omega0"}
    page.get_by_test_id("undo").click()   # its input is unconnected: not kept
    wait_for(page, f"!window.blockrun.editor.model().blocks.some(b => b.name === 'motor1_copy') && {IDLE}")
    save(page)
    assert "\n  rotor_forces: {type: RotorForces" in quad.read_text()
    assert main(["validate", str(quad)]) == 0


def test_export_the_level_as_svg_and_png(editor, tmp_path):
    import xml.etree.ElementTree as ET
    import numpy as np
    from PIL import Image
    page, _ = editor
    for level, stem in [("", "quad_fl"), ("controller", "quad_fl-controller")]:
        if level:
            open_level(page, "controller", "controller")
        names = page.evaluate("window.blockrun.editor.model().blocks.map(b => b.name)")
        with page.expect_download(timeout=20000) as svg:
            page.get_by_test_id("export-svg").click()
        assert svg.value.suggested_filename == f"{stem}.svg"
        text = Path(svg.value.path()).read_text()
        root = ET.fromstring(text)   # a standalone SVG document: it parses, with its styles inside
        assert root.tag == "{http://www.w3.org/2000/svg}svg" and "<style>" in text and ".wire" in text
        drawn = [g.get("data-testid") for g in root.iter("{http://www.w3.org/2000/svg}g")
                 if (g.get("class") or "").startswith("block")]
        assert drawn == [f"block-{n}" for n in names]
        wires = [p for p in root.iter("{http://www.w3.org/2000/svg}path") if "wire" in (p.get("class") or "")]
        assert len(wires) == page.evaluate("window.blockrun.editor.model().wires.length")
        with page.expect_download(timeout=20000) as png:
            page.get_by_test_id("export-png").click()
        assert png.value.suggested_filename == f"{stem}.png"
        picture = Image.open(png.value.path())
        width = page.evaluate("window.blockrun.editor.model().blocks.reduce((w, b) => Math.max(w, b.x + b.w), 0)")
        assert picture.format == "PNG" and picture.size[0] > 2 * width
        pixels = np.asarray(picture.convert("L"), dtype=float)
        assert pixels.min() < 100 and pixels.max() > 240 and (pixels < 200).mean() > 0.01   # drawn, on white


WIRES_THROUGH_BLOCKS = """() => {
  const m = window.blockrun.editor.model(), bad = [];
  for (const p of document.querySelectorAll('#canvas path.wire')) {
    const [to, port] = p.dataset.testid.slice(5).split('-');
    const w = m.wires.find((w) => w.to === to && w.to_port === port);
    const n = 120, length = p.getTotalLength();
    for (const b of m.blocks) {
      if (b.name === w.from || b.name === w.to) continue;
      for (let i = 0; i <= n; i++) {
        const q = p.getPointAtLength(length * i / n);
        if (q.x > b.x + 2 && q.x < b.x + b.w - 2 && q.y > b.y + 2 && q.y < b.y + b.h - 2) {
          bad.push(`${w.ref} -> ${w.to}.${w.to_port} through ${b.name}`); break;
        }
      }
    }
  }
  return bad;
}"""


def test_no_wire_is_drawn_through_a_block_on_quad_fl_s_levels(editor):
    page, _ = editor
    assert page.evaluate(WIRES_THROUGH_BLOCKS) == []
    open_level(page, "controller", "controller")
    assert page.evaluate("window.blockrun.editor.model().wires.filter(w => w.points).length") > 10
    assert page.evaluate(WIRES_THROUGH_BLOCKS) == []
    for inner in ("vertical", "attitude", "horizontal"):
        open_level(page, inner, f"controller/{inner}")
        assert page.evaluate(WIRES_THROUGH_BLOCKS) == [], inner
        page.get_by_test_id("crumb-controller").click()
        wait_for(page, f"window.blockrun.editor.level() === 'controller' && {IDLE}")


def test_add_a_block_from_the_library_and_set_the_simulation(editor):
    page, quad = editor
    assert page.get_by_test_id("palette-QuadcopterDynamics").count() == 1
    page.get_by_test_id("palette-search").fill("gain")
    assert page.get_by_test_id("palette-Integrator").count() == 0
    page.get_by_test_id("palette-Gain").click()
    wait_for(page, f"window.blockrun.editor.model().blocks.some(b => b.name === 'gain1') && {IDLE}")
    assert page.get_by_test_id("port-gain1-in").count() == 1
    errors = page.evaluate("window.blockrun.editor.errors()")
    assert len(errors) == 1 and "gain1" in errors[0]          # its input is not connected yet
    assert "error" in page.get_by_test_id("block-gain1").get_attribute("class")
    drag(page, port_centre(page, "u", "out1"), port_centre(page, "gain1", "in"))
    wait_for(page, f"window.blockrun.editor.errors().length === 0 && {IDLE}")
    page.get_by_test_id("canvas").click(position={"x": 5, "y": 5})
    t_end = page.get_by_test_id("sim-t_end")
    assert t_end.input_value() == "25.0"
    t_end.fill("5")
    t_end.press("Enter")
    wait_for(page, f"window.blockrun.editor.state().unsaved.length === 1 && {IDLE}")
    save(page)
    text = quad.read_text()
    assert "simulation: {t_end: 5, dt: 1.0e-3, solver: rk4}" in text and "gain1:" in text
    assert main(["validate", str(quad)]) == 0


def test_zoom_with_ctrl_wheel_and_pan_by_dragging_the_background(editor):
    page, _ = editor
    fit = page.evaluate("window.blockrun.editor.zoom()")
    assert 0.3 < fit < 1   # quad_fl's top level is fitted into the window
    page.get_by_test_id("zoom-in").click()
    assert page.evaluate("window.blockrun.editor.zoom()") == pytest.approx(fit * 1.25)
    page.mouse.move(500, 600)
    page.keyboard.down("Control")
    page.mouse.wheel(0, -100)
    page.keyboard.up("Control")
    wait_for(page, f"window.blockrun.editor.zoom() > {fit * 1.25 + 0.01}")
    drag(page, (900, 700), (600, 500))   # empty background, low on the canvas
    assert page.evaluate("document.getElementById('canvas-wrap').scrollLeft") > 100


def test_edit_the_record_list_from_the_page(editor):
    page, quad = editor
    before = quad.read_text()
    columns = lambda: page.evaluate("window.blockrun.editor.model().record.map(r => r.column)")  # noqa: E731
    assert columns()[:3] == ["x", "y", "z"] and page.get_by_test_id("record-omega4").count() == 1
    page.get_by_test_id("record-remove-omega4").click()
    wait_for(page, f"!window.blockrun.editor.model().record.some(r => r.column === 'omega4') && {IDLE}")
    page.get_by_test_id("record-up-y").click()
    wait_for(page, f"window.blockrun.editor.model().record[0].column === 'y' && {IDLE}")
    page.get_by_test_id("record-signal").fill("quad.nope")
    page.get_by_test_id("record-add").click()      # refused with the engine's message: nothing changes
    wait_for(page, f"window.blockrun.editor.notice().includes('nope') && {IDLE}")
    page.get_by_test_id("record-signal").fill("quad.position")
    page.get_by_test_id("record-as").fill("p")
    page.get_by_test_id("record-add").click()
    wait_for(page, f"window.blockrun.editor.model().record.some(r => r.column === 'p') && {IDLE}")
    page.get_by_test_id("block-motor4").click()   # a block's output recorded from its form
    page.get_by_test_id("record-port-omega").click()
    wait_for(page, f"window.blockrun.editor.model().record.some(r => r.column === 'motor4') && {IDLE}")
    assert page.evaluate("window.blockrun.editor.errors()") == []
    save(page)
    removed, added = _changed(before, quad.read_text())
    moved = {"  x: pos.out1", "  y: pos.out2"}   # one of the two lines is the moved one, as difflib sees it
    assert len(removed) == 3 and set(removed) - moved == {
        "  omega4: motor4", "      - {signals: [omega1, omega2, omega3, omega4], label: rotor speed, unit: rad/s}"}
    assert len(added) == 4 and set(added) - moved == {
        "  p: quad.position", "  motor4: motor4",
        "      - {signals: [omega1, omega2, omega3], label: rotor speed, unit: rad/s}"}
    lines = quad.read_text().splitlines()
    at = lines.index("record:")
    assert lines[at + 1:at + 3] == ["  y: pos.out2", "  x: pos.out1"]
    assert lines[at + 21:at + 23] == ["  p: quad.position", "  motor4: motor4"]
    assert main(["validate", str(quad)]) == 0


def _changed(before: str, after: str) -> tuple[list[str], list[str]]:
    import difflib
    diff = list(difflib.ndiff(before.splitlines(), after.splitlines()))
    return [d[2:] for d in diff if d.startswith("- ")], [d[2:] for d in diff if d.startswith("+ ")]


def test_run_from_the_page_shows_the_plots_then_fly_opens_the_saved_diagram(editor):
    page, quad = editor
    page.get_by_test_id("canvas").click(position={"x": 5, "y": 5})
    t_end = page.get_by_test_id("sim-t_end")
    t_end.fill("1.0")
    t_end.press("Enter")
    wait_for(page, f"window.blockrun.editor.state().unsaved.length === 1 && {IDLE}")
    started = time.perf_counter()
    page.get_by_test_id("run").click()
    wait_for(page, f"window.blockrun.editor.run() !== null && {IDLE}", 120)
    print(f"quad_fl run for 1 s from the page, plots shown: {(time.perf_counter() - started) * 1000:.0f} ms")
    assert page.get_by_test_id("run-status").inner_text().startswith("ok: 1000 steps to t = 1")
    assert page.get_by_test_id("figure-position").is_visible() and page.get_by_test_id("figure-trajectory").count() == 1
    assert page.evaluate("document.querySelector('[data-testid=figure-position]').naturalWidth") > 300
    if os.environ.get("BLOCKRUN_UPDATE_FIGURES"):
        page.screenshot(path=str(FIGURES / "editor-run.png"))
    page.get_by_test_id("results-close").click()
    assert not page.get_by_test_id("results").is_visible()
    page.get_by_test_id("fly").click()     # unsaved: the page says to save first, and the command
    wait_for(page, f"window.blockrun.editor.notice().includes('save first') && {IDLE}")
    assert page.get_by_test_id("notice-copy-the-command").count() == 1
    save(page)
    with page.context.expect_page(timeout=90000) as popup:
        page.get_by_test_id("fly").click()
    fly_page = popup.value
    fly_page.wait_for_load_state(timeout=60000)
    assert fly_page.url.startswith("http://127.0.0.1:") and fly_page.url != page.url
    assert "blockrun fly" in page.get_by_test_id("notice").inner_text()
    fly_page.close()


def test_the_library_shows_each_blocks_reference_text(editor):
    from blockrun.engine.app.docs import block_reference
    from blockrun.engine.model import registry
    page, _ = editor
    page.get_by_test_id("palette-Integrator").hover()
    wait_for(page, "document.querySelector('[data-testid=reference]').dataset.type === 'Integrator'")
    assert page.get_by_test_id("reference").inner_text() == block_reference(registry.get("Integrator"))
    page.get_by_test_id("block-quad").click()       # the selected block's type
    wait_for(page, "document.querySelector('[data-testid=reference]').dataset.type === 'QuadcopterDynamics'")
    assert "Parameters:" in page.get_by_test_id("reference").inner_text()


def test_a_list_param_is_edited_a_row_a_line_and_saved_as_that_rows_change(editor):
    page, quad = editor
    before = quad.read_text()
    page.get_by_test_id("block-joystick").click()
    script = page.get_by_test_id("param-script")
    rows = script.input_value().split("\n")
    assert len(rows) == 7 and rows[1] == "[1.0, 0.0, 0.5, 0.0, 0.0]"   # the file keeps its own spacing
    rows[1] = "[1.0, 0.0, 0.8, 0.0, 0.0]"
    script.fill("\n".join(rows))
    script.press("Control+Enter")
    wait_for(page, f"window.blockrun.editor.state().unsaved.length === 1 && {IDLE}")
    save(page)
    assert _changed(before, quad.read_text()) == (
        ["      - [1.0,  0.0, 0.5, 0.0, 0.0]     # climb at 0.5 m/s for 2 s: z_d = 1 m"],
        ["      - [1.0,  0.0, 0.8, 0.0, 0.0]     # climb at 0.5 m/s for 2 s: z_d = 1 m"])


def test_select_several_blocks_then_move_and_delete_them_as_one_edit(editor):
    page, quad = editor
    page.get_by_test_id("block-motor1").click()
    page.get_by_test_id("block-motor2").click(modifiers=["Shift"])
    page.get_by_test_id("block-motor3").click(modifiers=["Shift"])
    assert page.evaluate("window.blockrun.editor.selection()") == ["motor1", "motor2", "motor3"]
    assert page.get_by_test_id("form").inner_text().startswith("3 blocks selected")
    xs = page.evaluate("window.blockrun.editor.model().blocks.filter(b => b.name.startsWith('motor')).map(b => b.x)")
    box = page.get_by_test_id("block-motor2").locator("rect").bounding_box()
    drag(page, (box["x"] + 30, box["y"] + 10), (box["x"] + 30, box["y"] + 210))
    wait_for(page, f"window.blockrun.editor.model().blocks.filter(b => b.placed).length === 3 && {IDLE}")
    placed = page.evaluate("window.blockrun.editor.model().blocks.filter(b => b.placed).map(b => [b.name, b.x])")
    assert placed == [["motor1", xs[0]], ["motor2", xs[1]], ["motor3", xs[2]]]   # moved down together
    page.get_by_test_id("undo").click()          # the move of three blocks is one step
    wait_for(page, f"!window.blockrun.editor.model().blocks.some(b => b.placed) && {IDLE}")
    wrap = page.get_by_test_id("canvas").bounding_box()      # Shift-drag a rectangle around motors 1 to 4
    boxes = [page.get_by_test_id(f"block-motor{i}").locator("rect").bounding_box() for i in (1, 4)]
    page.keyboard.down("Shift")
    drag(page, (boxes[0]["x"] - 10, boxes[0]["y"] - 10),
         (boxes[1]["x"] + boxes[1]["width"] + 10, boxes[1]["y"] + boxes[1]["height"] + 10))
    page.keyboard.up("Shift")
    assert wrap is not None and page.evaluate("window.blockrun.editor.selection()") == [
        "motor1", "motor2", "motor3", "motor4"]
    page.keyboard.press("Delete")
    wait_for(page, f"!window.blockrun.editor.model().blocks.some(b => b.name.startsWith('motor')) && {IDLE}")
    assert page.evaluate("window.blockrun.editor.state().can_undo")
    page.get_by_test_id("undo").click()
    wait_for(page, f"window.blockrun.editor.model().blocks.filter(b => b.name.startsWith('motor')).length === 4 && {IDLE}")
    assert page.evaluate("window.blockrun.editor.errors()") == [] and quad.read_text() == (ROOT / "diagrams" / "quad_fl.yaml").read_text()


def test_plots_and_metrics_edited_from_the_page(editor):
    page, quad = editor
    before = quad.read_text()
    page.get_by_test_id("canvas").click(position={"x": 5, "y": 5})
    page.get_by_test_id("metric-add-0").fill("rms_z")
    page.get_by_test_id("metric-add-1").fill("rms(z - nope)")
    page.get_by_test_id("metric-add").click()           # refused with the engine's message: nothing changes
    wait_for(page, f"window.blockrun.editor.notice().includes('nope') && {IDLE}")
    assert page.evaluate("window.blockrun.editor.state().unsaved") == []
    page.get_by_test_id("metric-add-0").fill("rms_z")
    page.get_by_test_id("metric-add-1").fill("rms(z - z_d)")
    page.get_by_test_id("metric-add").click()
    wait_for(page, f"'rms_z' in window.blockrun.editor.model().metrics && {IDLE}")
    signals = page.get_by_test_id("plot-position-1-signals")
    assert signals.input_value() == "x, y"
    signals.fill("x, y, z")
    signals.press("Enter")
    wait_for(page, "window.blockrun.editor.model().plots[0].panels[1].signals.length === 3 && " + IDLE)
    page.get_by_test_id("plot-remove-top_view").click()
    wait_for(page, f"!window.blockrun.editor.model().plots.some(f => f.name === 'top_view') && {IDLE}")
    page.get_by_test_id("plot-add-0").fill("speeds")
    page.get_by_test_id("plot-add-1").fill("omega1, omega2")
    page.get_by_test_id("plot-add").click()
    wait_for(page, f"window.blockrun.editor.model().plots.some(f => f.name === 'speeds') && {IDLE}")
    assert page.evaluate("window.blockrun.editor.errors()") == []
    save(page)
    removed, added = _changed(before, quad.read_text())
    assert removed == ["      - {signals: [x, y], label: horizontal position, unit: m}", "  top_view:",
                       "    title: top view of the horizontal path", "    kind: xy", "    x: x", "    y: y", "    unit: m"]
    assert added == ["      - {signals: [x, y, z], label: horizontal position, unit: m}",
                     "  speeds: {title: speeds, panels: [{signals: [omega1, omega2], unit: rad/s}]}",
                     "metrics:", "  rms_z: rms(z - z_d)"]
    assert main(["validate", str(quad)]) == 0


def test_run_with_an_end_time_and_a_backend_chosen_on_the_page(editor):
    page, quad = editor
    page.get_by_test_id("run-t-end").fill("ten")
    page.get_by_test_id("run").click()
    wait_for(page, f"window.blockrun.editor.run() !== null && {IDLE}", 120)
    assert page.evaluate("window.blockrun.editor.run().status") == "refused"
    assert "--t-end 'ten' is not a number" in page.get_by_test_id("run-status").inner_text()
    page.get_by_test_id("run-t-end").fill("0.2")
    page.get_by_test_id("run-backend").select_option("interpreted")
    page.get_by_test_id("run").click()
    wait_for(page, f"window.blockrun.editor.run() !== null && {IDLE}", 120)
    assert page.get_by_test_id("run-status").inner_text().startswith("ok: 200 steps to t = 0.2")
    info = json.loads((quad.parent.parent / "out" / "quad_fl" / "run.json").read_text())
    assert info["backend"] == "interpreted" and info["t_end"] == 0.2
    assert quad.read_text() == (ROOT / "diagrams" / "quad_fl.yaml").read_text()   # the file's t_end untouched


def test_a_rename_other_diagrams_would_feel_asks_then_renames_there_too(editor):
    page, quad = editor
    sensors = quad.parent / "quad_fl_sensors.yaml"
    open_level(page, "controller", "controller")
    page.get_by_test_id("block-z_d").click()
    name = page.get_by_test_id("block-name")
    name.fill("z_ref")
    name.press("Enter")
    wait_for(page, f"window.blockrun.editor.notice().includes('which other diagrams use too') && {IDLE}")
    assert "quad_fl_sensors.yaml" in page.get_by_test_id("notice").inner_text()
    assert page.evaluate("window.blockrun.editor.state().unsaved") == []
    page.get_by_test_id("notice-rename-there-too").click()
    wait_for(page, f"window.blockrun.editor.model().blocks.some(b => b.name === 'z_ref') && {IDLE}")
    assert "quad_fl_sensors.yaml" in page.get_by_test_id("notice").inner_text()   # the note says where
    assert len(page.evaluate("window.blockrun.editor.state().unsaved")) == 4
    save(page)
    assert "signal: controller.z_ref" in sensors.read_text() and "signal: controller.z_ref" in quad.read_text()
    assert main(["validate", str(sensors)]) == 0 and main(["validate", str(quad)]) == 0
