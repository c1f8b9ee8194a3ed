"""Support for the browser tests of the live page: the real ``blockrun fly`` in a subprocess and
the system Chromium driven by Playwright.

Chromium is Debian's ``chromium`` package (``.ci/run`` installs it when missing); Playwright is
pointed at it, because no browser download is possible here. WebGL runs on SwiftShader (ANGLE's
software renderer): ``--use-angle=swiftshader --enable-unsafe-swiftshader`` gives a drawn canvas
headless without a GPU (``--disable-gpu`` is not needed and not used).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("BLOCKRUN_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",                      # root in a container: the sandbox cannot start
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",   # WebGL without a GPU
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-features=Translate,MediaRouter",
]
START_TIMEOUT_S = 60        # the server's first line (compiling quad_fl on a loaded machine)
STOP_TIMEOUT_S = 30


def require_chromium() -> str:
    """The Chromium executable, or a failure that says how to install it (no silent skip)."""
    if not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)):
        pytest.fail(f"the browser tests need Debian's chromium at {CHROMIUM}: apt-get install -y chromium "
                    "(.ci/run does it), or set BLOCKRUN_CHROMIUM to another Chromium executable")
    return CHROMIUM


def launch_browser(playwright):
    """Headless system Chromium with a fresh profile (Playwright's launch makes a temporary one)."""
    return playwright.chromium.launch(executable_path=require_chromium(), headless=True, args=CHROMIUM_ARGS)


def blockrun_command() -> list[str]:
    exe = shutil.which("blockrun", path=str(Path(sys.executable).parent)) or shutil.which("blockrun")
    return [exe] if exe else [sys.executable, "-c", "from blockrun.engine.app.cli import main; raise SystemExit(main())"]


class ServerProcess:
    """``blockrun COMMAND ... --port 0`` in a subprocess: `url` is the first line of its standard
    output (read with a bounded wait); `stop` sends SIGINT (the clean stop, recording complete)
    and waits, then kills only if it has not ended in STOP_TIMEOUT_S."""

    def __init__(self, args: list[str], cwd: Path) -> None:
        self.proc = subprocess.Popen([*blockrun_command(), *args, "--port", "0"],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=str(cwd))
        # stderr is drained all along (a full pipe would stall the server's log, and the server)
        self._err: list[str] = []
        self._drain = threading.Thread(target=lambda: self._err.extend(self.proc.stderr), daemon=True)
        self._drain.start()
        first: list[str] = []
        reader = threading.Thread(target=lambda: first.append(self.proc.stdout.readline()), daemon=True)
        reader.start()
        reader.join(START_TIMEOUT_S)
        line = first[0].strip() if first else ""
        if not line.startswith("http://"):
            self.stop()
            raise RuntimeError(f"blockrun {args[0]} printed no URL within {START_TIMEOUT_S} s: {line!r}\n{self.stderr}")
        self.url = line

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self._drain.join(10)
        return self.proc.returncode

    @property
    def stderr(self) -> str:
        return "".join(self._err)


class FlyProcess(ServerProcess):
    """``blockrun fly DIAGRAM --out OUT [args] --port 0`` (see ServerProcess); `state()` asks the
    server for its own view of the flight."""

    def __init__(self, diagram: Path, out: Path, *args: str) -> None:
        self.out = out
        super().__init__(["fly", str(diagram), "--out", str(out), *args], out.parent)

    def state(self) -> dict:
        """GET /state: the server's own view of the flight (status and latest frame)."""
        base = self.url.split("?")[0].rstrip("/")
        query = ("?" + self.url.split("?", 1)[1]) if "?" in self.url else ""
        with urllib.request.urlopen(f"{base}/state{query}", timeout=10) as r:
            return json.loads(r.read())


def wait_for(page, expression: str, timeout_s: float = 20.0, arg=None):
    """Wait (bounded) until the page's JavaScript `expression` (which may use `arg`) is truthy;
    returns its value."""
    handle = page.wait_for_function(f"arg => ({expression})", arg=arg, timeout=timeout_s * 1000, polling=50)
    return handle.json_value()


def wait_server(fly: FlyProcess, predicate, timeout_s: float = 20.0) -> dict:
    """Poll GET /state until `predicate(state)` holds (bounded); returns that state."""
    deadline = time.monotonic() + timeout_s
    while True:
        s = fly.state()
        if predicate(s):
            return s
        if time.monotonic() > deadline:
            raise TimeoutError(f"the server's state did not get there within {timeout_s} s: {s['status']}")
        time.sleep(0.05)


def stick_centre(page, testid: str) -> tuple[float, float, float]:
    """Centre x, y and radius (half the width) of a stick area, in page pixels."""
    b = page.get_by_test_id(testid).bounding_box()
    return b["x"] + b["width"] / 2, b["y"] + b["height"] / 2, b["width"] / 2
