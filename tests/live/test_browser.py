"""The live page in a real browser: headless system Chromium (Playwright) against the real
``blockrun fly`` in a subprocess.

One browser for the module, one quad_fl server shared by the tests that fly it (each starts a
fresh flight with the page's Reset button), separate servers where a test needs its own
recording or diagram. Every wait is bounded. Measured stick-to-frame latency and frame rates are
printed (``-s`` shows them) as information, never asserted.

The batch run and replay commands (no server, no browser) call the CLI's ``main()`` in this
process. Screenshots go to the test's temporary folder; with BLOCKRUN_UPDATE_FIGURES=1 they are also
written to docs/figures/live_*.png (the pictures of docs/live.md).
"""
from __future__ import annotations

import io
import os
import shutil
import statistics
from pathlib import Path

import numpy as np
import pytest
from PIL import Image  # matplotlib's dependency (the test extra)

from blockrun.engine.app.cli import main

from .browser_support import ROOT, FlyProcess, stick_centre, wait_for, wait_server


QUAD = ROOT / "diagrams" / "quad_fl.yaml"
CART = ROOT / "diagrams" / "cart.yaml"
FIGURES = ROOT / "docs" / "figures"
VIEWPORT = {"width": 1280, "height": 800}
GAMEPAD_MOCK = """
(() => {
  const pad = {id: 'Mock RC transmitter (test)', index: 0, connected: true, mapping: 'standard',
               timestamp: 0, axes: AXES, buttons: []};
  window.__pad = pad;
  Object.defineProperty(navigator, 'getGamepads', {value: () => [pad, null, null, null], configurable: true});
})();
"""


@pytest.fixture(scope="module")
def quad_fly(tmp_path_factory):
    fly = FlyProcess(QUAD, tmp_path_factory.mktemp("fly") / "out")
    yield fly
    fly.stop()


class Page:
    """A page of the live app in its own browser context, with its console errors collected."""

    def __init__(self, browser, url: str, init_script: str | None = None) -> None:
        self.context = browser.new_context(viewport=VIEWPORT)
        if init_script:
            self.context.add_init_script(init_script)
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(f"uncaught: {e}"))
        self.page.on("request", lambda r: self.requests.append(r.url))
        # generous bounds: on a loaded 2-core machine the page's 2 MB of three.js parses slowly
        self.page.goto(url, timeout=90_000)
        wait_for(self.page, "window.blockrun && window.blockrun.connected && window.blockrun.latest", 60)

    def js(self, expression: str, arg=None):
        return self.page.evaluate(expression, arg)

    def fresh_flight(self) -> None:
        """Reset (the page's button) and make sure the new flight runs."""
        before = self.js("window.blockrun.status ? window.blockrun.status.flight : 0")
        self.page.get_by_test_id("reset").click()
        wait_for(self.page, "window.blockrun.status && window.blockrun.status.flight > arg", 20, before)
        if self.js("window.blockrun.status.state") != "running":
            self.page.get_by_test_id("pause").click()          # says Resume while paused
        wait_for(self.page, "window.blockrun.latest.state === 'running' && window.blockrun.latest.t < 1.0", 20)

    def close(self) -> None:
        self.context.close()


@pytest.fixture
def open_page(browser):
    pages = []

    def make(url: str, init_script: str | None = None) -> Page:
        p = Page(browser, url, init_script)
        pages.append(p)
        return p
    yield make
    for p in pages:
        p.close()


def screenshot(locator, tmp_path: Path, name: str) -> Image.Image:
    path = tmp_path / f"{name}.png"
    locator.screenshot(path=str(path))
    if os.environ.get("BLOCKRUN_UPDATE_FIGURES") == "1":
        FIGURES.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, FIGURES / f"{name}.png")
    return Image.open(io.BytesIO(path.read_bytes())).convert("RGB")


def drag(page, testid: str, dx: float, dy: float, steps: int = 4) -> None:
    """Press a stick at its centre and move by (dx, dy) radii (up positive) in `steps` pointer
    moves; the button stays down."""
    cx, cy, r = stick_centre(page, testid)
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + dx * r, cy - dy * r, steps=steps)


# -- the page -------------------------------------------------------------------------------------------


def test_page_loads_offline_without_console_errors_and_the_webgl_canvas_is_drawn(quad_fly, open_page, tmp_path):
    p = open_page(quad_fly.url)
    wait_for(p.page, "window.blockrun.metrics.fps > 0", 20)
    shot = screenshot(p.page.get_by_test_id("scene"), tmp_path, "live_scene")
    assert p.errors == []
    # offline: every request went to the fly server itself (no CDN, no font or map service)
    origin = quad_fly.url.split("/?")[0].rstrip("/")
    assert p.requests and all(u.startswith(origin + "/") or u.startswith("data:") for u in p.requests), p.requests
    # the canvas is not blank: the sky/ground gradient alone has no dark pixels; the quadcopter
    # (dark grey body, red front) and its shadow do
    px = np.asarray(shot, dtype=int).reshape(-1, 3)
    dark = int((px.sum(axis=1) < 300).sum())
    red = int(((px[:, 0] > 150) & (px[:, 1] < 80) & (px[:, 2] < 80)).sum())
    assert dark > 200 and red > 20, (dark, red)
    assert len(np.unique(px, axis=0)) > 100
    # the hooks and the hello's layout: a quadcopter, so the 3D view is shown
    assert p.js("window.blockrun.hello.diagram") == "quad_fl"
    assert p.page.get_by_test_id("view").is_visible()
    assert p.js("typeof window.blockrun.latest.t") == "number" and p.js("'z' in window.blockrun.latest.values")


def test_hud_numbers_never_show_negative_zero_and_the_sticks_name_quad_fl_axes(quad_fly, open_page):
    p = open_page(quad_fly.url)
    got = p.js("""async () => {
      const { Hud, fixed, signed } = await import('./static/hud.js');
      const el = document.createElement('div');
      new Hud(el, document.createElement('div')).render(
        { t: 0.5, state: 'running', rtf: 1, values: {} },
        { speed: 1, sticks: [[-0.0001, 0], [0, 0.5]], fps: 30,
          quad: { position: [-0.001, 0.002, -0.0004], angles: [-1e-6, 0, 0] }, speedMps: -0.0 });
      return { text: el.textContent, f: [fixed(-0.0004), fixed(-1.234), fixed(NaN), fixed(-0.0004, 0)],
               s: [signed(-0.0004), signed(0.5), signed(-0.5)] };
    }""")
    assert got["f"] == ["0.00", "-1.23", "–", "0"] and got["s"] == ["0.00", "+0.50", "-0.50"]
    assert "altitude 0.00 m" in got["text"] and "-0.0" not in got["text"], got["text"]
    assert p.page.get_by_test_id("stick-left-label").inner_text() == "left: yaw ↔ · climb ↕"
    assert p.page.get_by_test_id("stick-right-label").inner_text() == "right: pitch θd ↔ · roll φd ↕"


def test_a_passing_message_goes_once_the_new_flight_runs_on(quad_fly, open_page):
    # a reset says so under the transmitter, and the words do not stand over the new flight
    p = open_page(quad_fly.url)
    p.js("window.blockrun.messageSeconds = 0.5")
    p.page.get_by_test_id("reset").click()
    wait_for(p.page, "window.blockrun.message && window.blockrun.message.text.startsWith('reset')", 20)
    wait_for(p.page, "window.blockrun.message.cleared", 20)
    assert p.page.get_by_test_id("message").inner_text() == ""
    assert p.errors == []


def test_the_left_stick_dragged_up_makes_it_climb_and_the_stick_springs_back(quad_fly, open_page):
    p = open_page(quad_fly.url)
    p.fresh_flight()
    z0 = p.js("window.blockrun.latest.values.z")
    drag(p.page, "stick-left", 0.0, 1.0)                 # by the area's radius: full deflection
    f = wait_for(p.page, "(f => f.inputs.joystick[1] > 0.98 && f.values.z > arg + 0.3 && f)(window.blockrun.latest)",
                 30, z0)
    assert f["inputs"]["joystick"][0] == 0.0 and f["inputs"]["joystick"][1] <= 1.0
    # the server's own state agrees (not just what the page shows)
    s = wait_server(quad_fly, lambda s: s["frame"]["values"]["z"] > z0 + 0.3)
    assert abs(s["frame"]["inputs"]["joystick"][1] - 1.0) < 0.02 and s["frame"]["values"]["vz"] > 0.1
    p.page.mouse.up()
    # released: back to the centre, on the page and in the inputs the server applies
    cx, cy, _ = stick_centre(p.page, "stick-left")
    wait_for(p.page, "window.blockrun.latest.inputs.joystick.every(v => v === 0)", 20)
    knob = p.page.get_by_test_id("stick-left").locator(".knob").bounding_box()
    assert abs(knob["x"] + knob["width"] / 2 - cx) < 1 and abs(knob["y"] + knob["height"] / 2 - cy) < 1
    wait_server(quad_fly, lambda s: s["frame"]["inputs"]["joystick"] == [0.0, 0.0, 0.0, 0.0])


def test_a_gamepad_yaws_it_and_its_mode_is_remembered(quad_fly, open_page):
    p = open_page(quad_fly.url, GAMEPAD_MOCK.replace("AXES", "[0.8, 0, 0, 0]"))
    p.fresh_flight()
    psi0 = p.js("window.blockrun.latest.values.psi")
    f = wait_for(p.page, "(f => f.values.psi > arg + 0.2 && f)(window.blockrun.latest)", 30, psi0)
    # axis 0 -> yaw (left_x) through the default dead band 0.05: (0.8 - 0.05) / 0.95
    assert abs(f["inputs"]["joystick"][0] - (0.8 - 0.05) / 0.95) < 1e-9
    assert f["inputs"]["joystick"][1:] == [0.0, 0.0, 0.0]
    p.page.get_by_test_id("settings").click()
    assert "Mock RC transmitter" in p.page.get_by_test_id("gamepad-status").inner_text()
    # mode 1: the climb is the right stick's vertical (axis 3, y down on a gamepad: inverted)
    p.page.get_by_test_id("gp-mode").select_option("1")
    p.js("window.__pad.axes = [0, 0, 0, -0.5]")
    f = wait_for(p.page, "(f => f.inputs.joystick[1] > 0 && f)(window.blockrun.latest)", 20)
    assert abs(f["inputs"]["joystick"][1] - (0.5 - 0.05) / 0.95) < 1e-9 and f["inputs"]["joystick"][3] == 0.0
    p.page.reload()
    wait_for(p.page, "window.blockrun && window.blockrun.connected && window.blockrun.latest", 30)
    assert p.js("JSON.parse(localStorage.getItem('blockrun.gamepad')).mode") == 1
    assert p.errors == []


def test_the_charts_receive_points_of_the_default_groups(quad_fly, open_page):
    p = open_page(quad_fly.url)
    charts = p.page.get_by_test_id("chart")
    wait_for(p.page, "[...document.querySelectorAll('[data-testid=chart]')].every(c => Number(c.dataset.points) > 5)", 30)
    signals = [charts.nth(i).get_attribute("data-signals") for i in range(charts.count())]
    assert signals == [",".join(g) for g in p.js("window.blockrun.hello.charts")]
    assert "z,z_d" in signals
    # a signal picked by the user: a new chart with its history
    p.page.get_by_test_id("chart-add").select_option("vz")
    wait_for(p.page, "(c => c && Number(c.dataset.points) > 5)([...document.querySelectorAll('[data-testid=chart]')].find(c => c.dataset.signals === 'vz'))", 30)


LATENCY_SAMPLES = 8


def test_stick_to_frame_latency_and_frame_rates_are_measured(quad_fly, open_page):
    """Every stick change comes back in a frame; information only (printed): the time from a
    pointer event to the first frame whose inputs reflect it, p50/p95 over 8 deflections and 8
    releases (each takes seconds on a loaded machine), and the frame rates."""
    p = open_page(quad_fly.url)
    p.fresh_flight()
    fps, frames = [], []
    for i in range(LATENCY_SAMPLES):
        n = p.js("window.blockrun.metrics.latencies.length")
        drag(p.page, "stick-right", 0.0, 0.2 + 0.05 * i, steps=1)   # one move, a new value every time
        wait_for(p.page, "window.blockrun.metrics.latencies.length > arg", 20, n)
        p.page.mouse.up()
        wait_for(p.page, "window.blockrun.metrics.latencies.length > arg + 1", 20, n)
        fps.append(p.js("window.blockrun.metrics.fps"))
        frames.append(p.js("window.blockrun.metrics.framesPerSecond"))
    lat = sorted(p.js("window.blockrun.metrics.latencies"))
    assert len(lat) == 2 * LATENCY_SAMPLES      # every stick change came back in a frame
    p50, p95 = statistics.median(lat), lat[int(round(0.95 * (len(lat) - 1)))]
    print(f"\nstick-to-frame latency over {len(lat)} pointer events: p50 {p50:.0f} ms, p95 {p95:.0f} ms; "
          f"3D frames drawn per second (median) {statistics.median(fps):.0f}, state frames received per "
          f"second (median) {statistics.median(frames):.0f} (headless Chromium, SwiftShader; machine load "
          f"{os.getloadavg()[0]:.1f})")


def test_a_flight_screenshot_for_the_docs(quad_fly, open_page, tmp_path):
    """Figure 4 by hand, shortened: climb, yaw right and tilt forward, then a picture."""
    p = open_page(quad_fly.url)
    p.fresh_flight()
    p.page.keyboard.down("KeyW")
    wait_for(p.page, "window.blockrun.latest.values.z_d > 1.0", 30)
    p.page.keyboard.up("KeyW")
    p.page.keyboard.down("KeyD")
    p.page.keyboard.down("ArrowUp")
    wait_for(p.page, "window.blockrun.latest.values.psi > 0.8", 30)
    p.page.keyboard.up("KeyD")
    t = p.js("window.blockrun.latest.t")
    wait_for(p.page, "window.blockrun.latest.t > arg + 1.0", 30, t)
    assert p.js("window.blockrun.latest.inputs.joystick") == [0.0, 0.0, 0.0, 1.0]
    screenshot(p.page, tmp_path, "live_page")
    p.page.keyboard.up("ArrowUp")
    assert p.errors == []


# -- a recording and its replay -------------------------------------------------------------------------


def test_a_flight_flown_in_the_browser_replays_offline_bit_for_bit(browser, open_page, tmp_path):
    out = tmp_path / "out"
    fly = FlyProcess(QUAD, out)
    try:
        p = open_page(fly.url)
        drag(p.page, "stick-left", 0.3, 0.8)
        wait_for(p.page, "window.blockrun.latest.values.z > 0.2", 30)
        p.page.mouse.up()
        drag(p.page, "stick-right", -0.5, 0.4)
        t = p.js("window.blockrun.latest.t")
        wait_for(p.page, "window.blockrun.latest.t > arg + 0.3", 30, t)
        p.page.mouse.up()
        wait_for(p.page, "window.blockrun.latest.inputs.joystick.every(v => v === 0)", 20)
        p.close()
    finally:
        assert fly.stop() == 0, fly.stderr
    sticks = (out / "sticks.csv").read_text().splitlines()
    assert len(sticks) >= 3 and any(",0.8," in row or row.endswith(",0.8") for row in sticks[1:]), sticks[:5]
    replay = tmp_path / "replay"
    assert main([str(QUAD), "--sticks", str(out / "sticks.csv"), "--out", str(replay), "-q"]) == 0
    live = (out / "signals.csv").read_bytes()
    assert live.count(b"\n") > 1000 and (replay / "signals.csv").read_bytes() == live


# -- a diagram without a quadcopter ---------------------------------------------------------------------


def test_a_diagram_without_a_quadcopter_flies_its_inport_from_the_sticks(open_page, tmp_path):
    fly = FlyProcess(CART, tmp_path / "out")
    try:
        p = open_page(fly.url)
        assert not p.page.get_by_test_id("view").is_visible()
        assert not any("three" in u for u in p.requests)      # no 3D: three.js is not even loaded
        # only the axes the diagram reads are labelled: its one Inport is the left vertical
        assert p.page.get_by_test_id("stick-left-label").inner_text() == "left: force ↕"
        assert p.page.get_by_test_id("stick-right-label").inner_text() == "right: not used by this diagram"
        assert "unused" in p.page.get_by_test_id("stick-right").get_attribute("class")
        assert "unused" not in p.page.get_by_test_id("stick-left").get_attribute("class")
        x0 = p.js("window.blockrun.latest.values.x")
        drag(p.page, "stick-left", 0.0, 1.0)                # left vertical -> the Inport 'force'
        f = wait_for(p.page, "(f => f.values.x > arg + 0.05 && f)(window.blockrun.latest)", 30, x0)
        assert abs(f["values"]["force"] - 1.0) < 0.02 and f["inputs"]["force"] == f["values"]["force"]
        # the HUD names the input in effect (not four stick axes the diagram does not read)
        wait_for(p.page, "document.querySelector('[data-testid=hud-sticks]').textContent === 'inputs force +1.00'", 20)
        wait_for(p.page, "[...document.querySelectorAll('[data-testid=chart]')].some(c => Number(c.dataset.points) > 10)", 20)
        screenshot(p.page, tmp_path, "live_cart")
        p.page.mouse.up()
        assert p.errors == []
    finally:
        fly.stop()


# -- blockrun view: a recorded run played back ------------------------------------------------------------


@pytest.fixture(scope="module")
def batch_run(tmp_path_factory):
    """quad_fl's scripted Figure 4 flight (25 s), run as a batch."""
    out = tmp_path_factory.mktemp("batch") / "quad_fl"
    assert main([str(QUAD), "--out", str(out), "-q"]) == 0
    return out


def test_view_html_plays_from_a_file_url_with_the_network_off(browser, batch_run, tmp_path):
    page_file = tmp_path / "flight.html"
    assert main(["view", str(batch_run), "--html", str(page_file)]) == 0
    assert "static/" not in page_file.read_text().split("<script type=\"importmap\">")[0]
    context = browser.new_context(viewport=VIEWPORT, offline=True)
    requests, errors = [], []
    # the network is off, and anything but the file itself would be refused and noted
    context.route("**/*", lambda route: (requests.append(route.request.url),
                                        route.continue_() if route.request.url.startswith("file:") else route.abort()))
    try:
        page = context.new_page()
        page.on("console", lambda m: m.type == "error" and errors.append(m.text))
        page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
        page.goto(page_file.as_uri())
        wait_for(page, "window.blockrun && window.blockrun.latest && window.blockrun.latest.t > 0.5", 60)
        before = np.asarray(Image.open(io.BytesIO(page.get_by_test_id("scene").screenshot())).convert("RGB"), dtype=int)
        t0 = page.evaluate("window.blockrun.latest.t")
        # it plays by itself: time advances and the picture changes (at least the rotors turn)
        wait_for(page, "window.blockrun.latest.t > arg + 0.5", 60, t0)
        after = np.asarray(Image.open(io.BytesIO(page.get_by_test_id("scene").screenshot())).convert("RGB"), dtype=int)
        assert before.shape == after.shape and np.abs(before - after).sum(axis=2).astype(bool).sum() > 500
        assert page.evaluate("window.blockrun.hello.mode") == "view" and page.evaluate("window.blockrun.connected")
        assert requests == [page_file.as_uri()] and errors == []
    finally:
        context.close()


def test_view_serves_a_run_with_a_time_slider_play_pause_and_speed(batch_run, open_page, tmp_path):
    from .browser_support import ServerProcess
    server = ServerProcess(["view", str(batch_run)], tmp_path)
    try:
        p = open_page(server.url)
        assert p.js("window.blockrun.hello.diagram") == "quad_fl" and not p.page.get_by_test_id("stick-left").is_visible()
        hud_state = "document.querySelector('[data-testid=hud-state]').textContent === arg"
        wait_for(p.page, hud_state, 20, "playing")              # a recording plays: never 'running'
        assert p.page.get_by_test_id("state").inner_text() == "playing"
        assert "playback ×1" in p.page.get_by_test_id("hud-rtf").inner_text()
        p.page.get_by_test_id("pause").click()                          # pause
        wait_for(p.page, "window.blockrun.status.state === 'paused'", 20)
        wait_for(p.page, hud_state, 20, "paused")
        slider = p.page.get_by_test_id("time-slider")
        slider.evaluate("(s) => { s.value = '5.0'; s.dispatchEvent(new Event('input')); }")
        f = wait_for(p.page, "(f => Math.abs(f.t - 5.0) < 0.02 && f)(window.blockrun.latest)", 20)
        # the frame is the recording's sample: z at 5 s is the 1 m the climb reached
        assert abs(f["values"]["z"] - 1.0) < 0.05 and f["quads"]["quad"]["position"][2] == f["values"]["z"]
        p.page.get_by_test_id("step").click()
        wait_for(p.page, "window.blockrun.latest.t > 5.0 && window.blockrun.latest.t < 5.05", 20)
        p.page.get_by_test_id("speed").select_option("10")
        p.page.get_by_test_id("pause").click()                          # play at 10x to the end
        wait_for(p.page, "window.blockrun.status.state === 'ended' && window.blockrun.latest.t === window.blockrun.hello.t_end", 60)
        assert p.js("window.blockrun.hello.t_end") == 25.0
        wait_for(p.page, hud_state, 20, "ended")
        assert p.errors == []
    finally:
        server.stop()


# -- restart with params, and a fault ---------------------------------------------------------------------


def test_restart_with_a_changed_param_from_the_settings_form(quad_fly, open_page):
    p = open_page(quad_fly.url)
    p.page.get_by_test_id("settings").click()
    field = p.page.get_by_test_id("param-k1_z")
    assert float(field.input_value()) == 2.0                  # the diagram's value, from the hello
    before = p.js("window.blockrun.status.flight")
    field.fill("3 * 2")
    p.page.get_by_test_id("restart").click()
    flight = wait_for(p.page, "window.blockrun.status.flight > arg && window.blockrun.status.flight", 30, before)
    # the server's restart message, on the form: window.blockrun.status may already hold a later
    # status (a loaded machine's 'contact restored' replaced it once), the form keeps this one
    wait_for(p.page, "document.querySelector('[data-testid=params-message]').textContent.includes('k1_z=3 * 2')", 20)
    # the server's fresh hello after the restart: the form shows the value now in force
    wait_for(p.page, "window.blockrun.hello.params.k1_z === 6", 20)
    assert float(field.input_value()) == 6.0
    # a value the engine refuses: the server's located message on the form, the flight unchanged
    field.fill("3 *")
    p.page.get_by_test_id("restart").click()
    e = wait_for(p.page, "window.blockrun.errors.find(e => e.code === 'bad_param')", 30)
    assert "k1_z" in e["message"]
    wait_for(p.page, "document.querySelector('[data-testid=params-message]').textContent === arg", 10, e["message"])
    assert p.js("window.blockrun.status.flight") == flight


NAN_AT = """\
blockrun: 1
name: nan_at
params: {t_fault: 0.5}
simulation: {t_end: 10.0, dt: 0.001}
blocks:
  u:    {type: Inport}
  clk:  {type: Clock}
  neg:  {type: Gain, gain: -1.0, inputs: [clk]}
  left: {type: Bias, bias: t_fault, inputs: [neg]}
  root: {type: Sqrt, inputs: [left]}
record: {root: root, u: u}
"""


def test_a_fault_pauses_the_flight_and_the_page_names_block_port_and_time(open_page, tmp_path):
    diagram = tmp_path / "nan_at.yaml"
    diagram.write_text(NAN_AT)
    fly = FlyProcess(diagram, tmp_path / "out")
    try:
        p = open_page(fly.url)
        fault = wait_for(p.page, "window.blockrun.status && window.blockrun.status.fault", 30)
        box = p.page.get_by_test_id("fault")
        assert box.is_visible() and p.js("window.blockrun.status.state") == "fault"
        where = p.page.get_by_test_id("fault-where").inner_text()
        assert fault["block"] == "root" and fault["block"] in where and fault["port"] in where
        assert f"t = {fault['t']:.3f} s" in where and fault["message"] in box.inner_text()
        assert p.page.get_by_test_id("state").inner_text() == "fault"
        # the server keeps serving: Reset starts a new flight and the box goes away
        p.page.get_by_test_id("reset").click()
        wait_for(p.page, "window.blockrun.status.fault === null && window.blockrun.status.flight > 1", 30)
        assert not box.is_visible()
        assert p.errors == []
    finally:
        fly.stop()
