"""Fixtures of the live tests: small diagrams, a real fly server on a free port in a thread
(stopped in teardown), and a WebSocket test client whose every wait is bounded."""
from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from blockrun.engine import load, load_text

ROOT = Path(__file__).resolve().parents[2]
QUAD = ROOT / "diagrams" / "quad_fl.yaml"

#: A host Inport integrated, and a square root of (t_fault - t): NaN just after t_fault.
NAN_AT = """
blockrun: 1
name: nan_at
params: {t_fault: 0.05, gain: 1.0}
simulation: {t_end: 1.0, dt: 0.001}
blocks:
  u:    {type: Inport}
  clk:  {type: Clock}
  neg:  {type: Gain, gain: -1.0, inputs: [clk]}
  left: {type: Bias, bias: t_fault, inputs: [neg]}
  root: {type: Sqrt, inputs: [left]}
  g:    {type: Gain, gain: gain, inputs: [u]}
  x:    {type: Integrator, inputs: [g]}
record: {root: root, x: x, g: g}
"""

#: A cheap diagram for pacing: a host Inport into an integrator.
SIMPLE = """
blockrun: 1
name: simple
params: {gain: 1.0}
simulation: {t_end: 1.0, dt: 0.001}
blocks:
  u: {type: Inport}
  g: {type: Gain, gain: gain, inputs: [u]}
  x: {type: Integrator, inputs: [g]}
record: {x: x, g: g}
"""


@pytest.fixture(scope="module")
def browser():
    """Headless system Chromium (browser_support.launch_browser), one per test module."""
    import playwright.sync_api as playwright_api
    from .browser_support import launch_browser
    with playwright_api.sync_playwright() as p:
        b = launch_browser(p)
        yield b
        b.close()


@pytest.fixture
def quad():
    return load(QUAD)


@pytest.fixture
def nan_diagram():
    return load_text(NAN_AT)


@pytest.fixture
def simple():
    return load_text(SIMPLE)


class Client:
    """A protocol test client (websockets' sync client) with bounded waits."""

    def __init__(self, url: str, origin: str | None = None) -> None:
        from websockets.sync.client import connect
        headers = {"Origin": origin} if origin else None
        self.ws = connect(url, open_timeout=10, additional_headers=headers, max_size=2 ** 22).__enter__()
        self.hello = self.next("hello")

    def send(self, msg) -> None:
        self.ws.send(msg if isinstance(msg, str) else json.dumps(msg))

    def next(self, kind: str, timeout: float = 10.0, where=lambda m: True, seen: list | None = None) -> dict:
        """The next message of type `kind` satisfying `where` (others are skipped; `seen` gets
        the type of every message read, that one included)."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {kind} message within {timeout} s")
            m = json.loads(self.ws.recv(timeout=left))
            if seen is not None:
                seen.append(m["type"])
            if m["type"] == kind and where(m):
                return m

    def close(self) -> None:
        self.ws.close()


class FlyServer:
    """A LiveRuntime and its fly app served by uvicorn in a thread."""

    def __init__(self, diagram, host="127.0.0.1", out=None, **kw) -> None:
        from blockrun.engine.app.live.fly import make_app
        from blockrun.engine.app.live.flights import FlightRecorder
        from blockrun.engine.app.live.runtime import LiveRuntime
        from blockrun.engine.app.live.server import Guard, LocalServer
        rec = FlightRecorder(out, diagram_arg=str(QUAD)) if out is not None else None
        self.rt = LiveRuntime(diagram, recorder=rec, **kw)
        self.guard = Guard(host)
        self.server = LocalServer(make_app(self.rt, self.guard), host=host, port=0, token=self.guard.token)
        self.rt.start(paused=True)
        self.server.start()
        assert self.server.wait_started(10)

    @property
    def ws_url(self) -> str:
        return self.server.url.replace("http://", "ws://").replace("/?", "/ws?").rstrip("/") + (
            "" if "?" in self.server.url else "/ws")

    def client(self, **kw) -> Client:
        return Client(self.ws_url, **kw)

    def stop(self) -> None:
        self.server.stop()
        self.rt.stop()


@pytest.fixture
def fly_server():
    servers = []

    def make(diagram, **kw) -> FlyServer:
        s = FlyServer(diagram, **kw)
        servers.append(s)
        return s
    yield make
    for s in servers:
        s.stop()
