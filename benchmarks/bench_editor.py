"""The editor page (issue #13): wall seconds a user waits, in headless Chromium (Playwright driving
the system /usr/bin/chromium, as tests/live does) against the real ``blockrun edit`` on a copy of
diagrams/quad_fl.yaml:

- load: from navigation to every top-level block of quad_fl drawn (their names from the engine's
  own load of the file, not from the page);
- open controller: from the double-click on the controller block to every block of that level drawn;
- a param change: from Enter in the form's ``k1_z`` field to the validation result shown (the op
  applied, the diagram compiled by the engine, the level redrawn): a valid value (the header says
  ``valid, unsaved``) and one the engine refuses (its message in the Problems list); undone between
  repetitions.

Times are read in the page (``performance.now()``: the navigation's start, the event's time stamp,
the first animation frame that shows the result), median of 5 (3 with --quick) after one untimed
warm-up; the range is in the note. A fresh browser context per load repetition (no page cache).

    python -m benchmarks.bench_editor [--quick]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from .common import QUAD_FL, ROOT, Row, machine, markdown_table

WORKLOAD = "editor"
TITLE = "Editor page (blockrun edit, headless Chromium, wall seconds)"
ABOUT = ("Wall seconds a user of `blockrun edit diagrams/quad_fl.yaml` waits, read in the page "
         "(performance.now(): from navigation or the input event to the first frame showing the result), "
         "median of 5 (3 with --quick) after a warm-up, range in the note.")
COLUMNS = ["system", "wall s", "note"]

CHROMIUM = os.environ.get("BLOCKRUN_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-first-run", "--disable-features=Translate,MediaRouter"]
START_TIMEOUT_S = 60
WAIT_MS = 60_000
IDLE = "window.blockrun && window.blockrun.editor.idle()"
#: true once every block named in `names` has its node on the canvas
ALL_DRAWN = "arg.names.every(n => document.querySelector(`[data-testid=\"block-${n}\"]`))"


class _Editor:
    """``blockrun edit diagrams/quad_fl.yaml --port 0`` on a copy of diagrams/, in `folder`."""

    def __init__(self, folder: Path) -> None:
        exe = Path(sys.executable).with_name("blockrun")
        cmd = [str(exe)] if exe.exists() else [
            sys.executable, "-c", "import sys; from blockrun.engine.app.cli import main; sys.exit(main())"]
        self.proc = subprocess.Popen([*cmd, "edit", "diagrams/quad_fl.yaml", "--port", "0"], cwd=folder,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        first: list[str] = []
        reader = threading.Thread(target=lambda: first.append(self.proc.stdout.readline()), daemon=True)
        reader.start()
        reader.join(START_TIMEOUT_S)
        self.url = first[0].strip() if first else ""
        if not self.url.startswith("http://"):
            self.stop()
            raise RuntimeError(f"blockrun edit printed no URL within {START_TIMEOUT_S} s: {self.url!r}")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)


def _until(page, expression: str) -> None:
    """Wait (bounded) until the page's `expression` holds (not timed)."""
    page.wait_for_function(f"() => ({expression})", timeout=WAIT_MS)


def _watch(page, event: str, condition: str, arg=None) -> None:
    """From the next `event` (keydown: Enter only), check `condition` at every animation frame in
    the page; window.__took is then the time from the event's time stamp to the first frame where
    it holds [ms] (measured in the page: Playwright's own waits start late on a loaded machine)."""
    page.evaluate("""([ev, arg]) => { window.__took = null; const on = (e) => {
        if (ev === 'keydown' && e.key !== 'Enter') return;
        document.removeEventListener(ev, on, true);
        const tick = () => { if (%s) window.__took = performance.now() - e.timeStamp;
                             else requestAnimationFrame(tick); };
        requestAnimationFrame(tick); };
        document.addEventListener(ev, on, true); }""" % condition, [event, arg])


def _took(page) -> float:
    """The time `_watch` measured [s] (bounded wait)."""
    return page.wait_for_function("window.__took !== null && window.__took", timeout=WAIT_MS).json_value() / 1000


def _load_and_open(browser, url: str, top: list[str], controller: list[str]) -> tuple[float, float, float]:
    """(navigation -> every top-level block drawn, the page's own part of it: its script's start ->
    the model drawn, double-click -> every controller block drawn) [s]."""
    context = browser.new_context(viewport={"width": 1400, "height": 850})
    try:
        # checked at every animation frame from the document's start (Playwright's own wait would
        # start after the load event, possibly after the blocks were drawn)
        context.add_init_script("""(() => { const arg = {names: %s}; const tick = () => {
            if (%s && %s) window.__drawn = performance.now(); else requestAnimationFrame(tick); };
            requestAnimationFrame(tick); })();""" % (json.dumps(top), IDLE, ALL_DRAWN))
        page = context.new_page()
        page.goto(url)
        loaded = page.wait_for_function("window.__drawn", timeout=WAIT_MS).json_value() / 1000   # from navigation
        _until(page, "window.blockrun.editor.loadMs !== undefined")
        own = page.evaluate("window.blockrun.editor.loadMs") / 1000
        _watch(page, "dblclick", f"{IDLE} && window.blockrun.editor.level() === 'controller' && {ALL_DRAWN}",
               {"names": controller})
        page.get_by_test_id("block-controller").dblclick()
        return loaded, own, _took(page)
    finally:
        context.close()


def _param_change(page, value: str, shown: str) -> tuple[float, list[float]]:
    """Enter in the k1_z field with `value` -> `shown` true, then undone: (that time, [the request
    from sent to its answer drawn, the engine's load + compile on the server, the redraw]) [s]."""
    field = page.get_by_test_id("param-k1_z")
    field.fill(value)
    _watch(page, "keydown", f"{IDLE} && ({shown})")
    field.press("Enter")
    took = _took(page)
    e = "window.blockrun.editor"
    parts = [v / 1000 for v in page.evaluate(f"[{e}.callMs(), {e}.state().validate_ms, {e}.renderMs()]")]
    page.get_by_test_id("undo").click()
    _until(page, f"{IDLE} && document.getElementById('status').textContent === 'valid'")
    return took, parts


def _row(system: str, values: list[float], note: str, *parts: tuple[str, list[float]]) -> Row:
    extra = "".join(f"; {what} median {statistics.median(v):.3f} s" for what, v in parts)
    return Row(WORKLOAD, system, wall_s=statistics.median(values),
               note=f"{note}; {min(values):.3f} to {max(values):.3f} s over {len(values)}{extra}")


def run(quick: bool) -> list[Row]:
    import playwright.sync_api as playwright_api
    from blockrun.engine import load

    repeats = 3 if quick else 5
    diagram = load(QUAD_FL)
    top = list(diagram.blocks)
    controller = list(diagram.blocks["controller"].sub.blocks)
    loads, owns, opens, valid, invalid, calls, checks, draws = [], [], [], [], [], [], [], []
    with tempfile.TemporaryDirectory(prefix="blockrun-bench-editor-") as tmp:
        shutil.copytree(ROOT / "diagrams", Path(tmp) / "diagrams")
        server = _Editor(Path(tmp))
        try:
            with playwright_api.sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
                try:
                    _load_and_open(browser, server.url, top, controller)          # warm-up, untimed
                    for _ in range(repeats):
                        loaded, own, opened = _load_and_open(browser, server.url, top, controller)
                        loads.append(loaded)
                        owns.append(own)
                        opens.append(opened)
                    page = browser.new_page(viewport={"width": 1400, "height": 850})
                    page.goto(server.url)
                    _until(page, IDLE)
                    ok = "document.getElementById('status').textContent === 'valid, unsaved'"
                    bad = ("document.getElementById('status').textContent === 'invalid, unsaved' && "
                           "window.blockrun.editor.errors().length > 0 && "
                           "document.getElementById('errors').textContent.includes('k1_zz')")
                    _param_change(page, "2.5", ok)                                   # warm-up, untimed
                    for i in range(repeats):
                        took, (call, engine, draw) = _param_change(page, f"{2.5 + 0.1 * (i + 1):.1f}", ok)
                        valid.append(took)
                        calls.append(call)
                        checks.append(engine)
                        draws.append(draw)
                        invalid.append(_param_change(page, "k1_zz", bad)[0])
                finally:
                    browser.close()
        finally:
            server.stop()
    return [_row("load: every top-level block drawn", loads, f"from navigation, {len(top)} blocks",
                 ("the page's script start -> drawn", owns)),
            _row("open the controller subsystem", opens, f"from the double-click, {len(controller)} blocks"),
            _row("param change -> valid shown", valid, "Enter in k1_z -> header 'valid, unsaved'",
                 ("the request sent -> answer drawn", calls), ("in it the engine's load + compile", checks),
                 ("the redraw", draws)),
            _row("param change -> engine's error shown", invalid, "k1_z = k1_zz -> its message in Problems")]


def targets(rows: list[Row]) -> list[tuple[str, str, bool | None]]:
    return []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bench_editor", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 repetitions instead of 5")
    args = ap.parse_args(argv)
    info, load_before = machine(), os.getloadavg()[0]
    rows = run(args.quick)
    print(f"# {TITLE}\n\nMeasured {info['date']} on {info['cpu']} ({info['cores']} logical cores), "
          f"{info['platform']}, load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after.\n\n{ABOUT}\n")
    print(markdown_table(rows, COLUMNS))
    return 0


if __name__ == "__main__":
    sys.exit(main())
