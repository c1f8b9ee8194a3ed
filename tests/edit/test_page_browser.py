"""The editor page in a real browser: it asks before a delete that other diagrams would feel (as for
a rename), and a field committed with Enter sends its op once. Headless system Chromium (Playwright)
against the real ``blockrun edit`` in a subprocess, on a copy of the shipped diagrams. Every wait is
bounded; nothing is timed."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from blockrun.engine.app.cli import main

from ..live.browser_support import ROOT, ServerProcess, launch_browser, wait_for

IDLE = "window.blockrun && window.blockrun.editor.idle()"


def _serve(tmp_path: Path, diagram: str):
    """(the page, the copied diagrams folder, the page's /api/apply requests) with
    ``blockrun edit diagrams/DIAGRAM`` serving it; stopped after."""
    import playwright.sync_api as playwright_api
    diagrams = Path(shutil.copytree(ROOT / "diagrams", tmp_path / "diagrams"))
    proc = ServerProcess(["edit", f"diagrams/{diagram}"], tmp_path)
    problems: list[str] = []
    applied: list[str] = []
    try:
        with playwright_api.sync_playwright() as p:
            browser = launch_browser(p)
            try:
                page = browser.new_page(viewport={"width": 1400, "height": 850})
                page.on("pageerror", lambda e: problems.append(str(e)))
                page.on("request", lambda r: applied.append(r.post_data or "") if r.url.endswith("/api/apply") else None)
                page.goto(proc.url)
                wait_for(page, IDLE, 60)
                yield page, diagrams, applied
            finally:
                browser.close()
    finally:
        code = proc.stop()
    assert problems == []
    assert code == 0, proc.stderr


@pytest.fixture
def editor(tmp_path):
    yield from _serve(tmp_path, "quad_fl.yaml")


@pytest.fixture
def small(tmp_path):
    yield from _serve(tmp_path, "mass_spring.yaml")


def test_a_delete_other_diagrams_would_feel_asks_then_deletes_there_too(editor):
    page, diagrams, _ = editor
    sensors, quad = diagrams / "quad_fl_sensors.yaml", diagrams / "quad_fl.yaml"
    page.get_by_test_id("block-controller").dblclick()
    wait_for(page, f"window.blockrun.editor.level() === 'controller' && {IDLE}")
    page.get_by_test_id("block-z_d").click()
    page.keyboard.press("Delete")
    wait_for(page, f"window.blockrun.editor.notice().includes('which other diagrams use too') && {IDLE}")
    notice = page.get_by_test_id("notice").inner_text()
    assert "deleting it would break" in notice and "quad_fl_sensors.yaml" in notice
    assert page.evaluate("window.blockrun.editor.model().blocks.some(b => b.name === 'z_d')")
    assert page.evaluate("window.blockrun.editor.selection()") == ["z_d"]   # still selected while asked
    assert page.evaluate("window.blockrun.editor.state().unsaved") == []
    page.get_by_test_id("notice-delete-there-too").click()
    wait_for(page, f"!window.blockrun.editor.model().blocks.some(b => b.name === 'z_d') && {IDLE}")
    assert "quad_fl_sensors.yaml" in page.get_by_test_id("notice").inner_text()   # the note says where
    assert len(page.evaluate("window.blockrun.editor.state().unsaved")) == 4
    page.get_by_test_id("save").click()
    wait_for(page, f"window.blockrun.editor.notice().startsWith('saved') && {IDLE}")
    assert "controller.z_d" not in sensors.read_text() and "controller.z_d" not in quad.read_text()
    assert main(["validate", str(sensors)]) == 0 and main(["validate", str(quad)]) == 0


def test_a_field_committed_with_enter_sends_its_op_once(small):
    page, diagrams, applied = small
    field = page.locator('[data-testid^="param-"]').first
    name = field.get_attribute("data-testid")[len("param-"):]
    field.fill("0.75")
    field.press("Enter")          # the answer redraws the form: the old field must not send it again
    wait_for(page, f"window.blockrun.editor.state().unsaved.length === 1 && {IDLE}")
    page.get_by_test_id("canvas").click(position={"x": 5, "y": 5})    # another redraw, focus elsewhere
    wait_for(page, IDLE)
    assert len(applied) == 1 and f'"path":"params.{name}","value":"0.75"' in applied[0]
    page.get_by_test_id("undo").click()   # one step undoes it
    wait_for(page, f"window.blockrun.editor.state().unsaved.length === 0 && {IDLE}")
    assert (diagrams / "mass_spring.yaml").read_text() == (ROOT / "diagrams" / "mass_spring.yaml").read_text()
