"""The editor page asks before a delete that other diagrams would feel (as for a rename): headless
system Chromium (Playwright) against the real ``blockrun edit`` in a subprocess, on a copy of the
shipped diagrams. Every wait is bounded; nothing is timed."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from blockrun.engine.app.cli import main

from ..live.browser_support import ROOT, ServerProcess, launch_browser, wait_for

IDLE = "window.blockrun && window.blockrun.editor.idle()"


@pytest.fixture
def editor(tmp_path):
    """(the page, the copied diagrams folder) with ``blockrun edit diagrams/quad_fl.yaml`` serving it."""
    import playwright.sync_api as playwright_api
    diagrams = Path(shutil.copytree(ROOT / "diagrams", tmp_path / "diagrams"))
    proc = ServerProcess(["edit", "diagrams/quad_fl.yaml"], tmp_path)
    problems: list[str] = []
    try:
        with playwright_api.sync_playwright() as p:
            browser = launch_browser(p)
            try:
                page = browser.new_page(viewport={"width": 1400, "height": 850})
                page.on("pageerror", lambda e: problems.append(str(e)))
                page.goto(proc.url)
                wait_for(page, IDLE, 60)
                yield page, diagrams
            finally:
                browser.close()
    finally:
        code = proc.stop()
    assert problems == []
    assert code == 0, proc.stderr


def test_a_delete_other_diagrams_would_feel_asks_then_deletes_there_too(editor):
    page, diagrams = editor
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
