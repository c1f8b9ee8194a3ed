"""``blockrun fly``: a diagram flown live from the browser page (the WebSocket hub and the
command's logic; engine/app/cli.py only parses the options).

One client controls (the first to connect; when it leaves, the longest-connected watcher takes
over), every other client watches read-only. The flight starts paused and the first controlling
client's connection starts it. Frames go to each client at the runtime's frame rate; a client
too slow to take every frame gets the latest one (frames are never queued up), status and error
messages are never dropped.
"""
from __future__ import annotations

import asyncio
import json
import logging
import sys
import time
import webbrowser
from pathlib import Path
from typing import Any

import numpy as np

from ...base.errors import DiagramError, Location
from ..cmdline import number, parse_sets
from . import protocol
from .protocol import ProtocolError, RateLimit

log = logging.getLogger("blockrun.live")
STATIC = Path(__file__).with_name("static")
#: Error frames for refused messages are sent at most this often per client [s] (all are counted).
ERROR_FRAME_INTERVAL_S = 0.05


def hello(rt: Any, role: str) -> dict:
    """The first message to a client, and again to every client after a restart (protocol v1)."""
    plan = rt.plan
    units = plan.record_units
    record = [{"name": name, "unit": units.get(name, "")} for name, _ in plan.record]
    names = [r["name"] for r in record]
    inputs = [{"name": s.name, "kind": s.kind, "axes": list(s.axes) if s.shape else [], "shape": list(s.shape)}
              for s in rt.slots]
    quads = []
    for nd in plan.nodes:
        if nd.type == "QuadcopterDynamics":
            quads.append({"path": nd.path, "lx": _first(getattr(nd.p, "lx", None)),
                          "ly": _first(getattr(nd.p, "ly", None))})
    setpoint = {axis: (f"{axis}_d" if f"{axis}_d" in names else None) for axis in ("x", "y", "z", "psi")}
    return {"type": "hello", "protocol": protocol.PROTOCOL, "role": role, "diagram": plan.name,
            "dt": plan.dt, "t_end": rt.t_end, "speed": rt.speed, "frame_hz": rt.frame_hz,
            "record": record, "inputs": inputs, "quadcopters": quads, "setpoint": setpoint,
            "charts": default_charts(rt.diagram, names), "params": _params(plan.params[0]),
            "failsafe_s": rt.failsafe_s}


def default_charts(diagram: Any, names: list[str]) -> list[list[str]]:
    """Chart groups of record names: the diagram's time-plot panels (signals, then their set
    points), else one chart per record column (at most 8)."""
    groups = []
    for spec in getattr(diagram, "plots", {}).values():
        if spec.kind != "time":
            continue
        for panel in spec.panels:
            group = []
            for i, s in enumerate(panel.signals):
                group.append(s)
                if i < len(panel.commanded) and panel.commanded[i]:
                    group.append(panel.commanded[i])
            group = [g for g in group if g in names]
            if group:
                groups.append(group)
    return groups or [[n] for n in names[:8]]


def _first(v: Any) -> float | None:
    try:
        return float(np.asarray(v, dtype=float).reshape(-1)[0])
    except (TypeError, ValueError, IndexError):
        return None


def _params(values: dict) -> dict:
    out = {}
    for k, v in values.items():
        a = np.asarray(v)
        if a.dtype.kind in "fiub":
            out[k] = a.tolist()
    return out


class _Client:
    def __init__(self, ws: Any, role: str) -> None:
        self.ws = ws
        self.role = role
        self.queue: list[str] = []
        self.frame: str | None = None
        self.wake = asyncio.Event()
        self.errors = 0
        self.last_error_frame = 0.0
        self.rate = RateLimit()
        self.joined = time.monotonic()


class FlyHub:
    """The /ws endpoint of ``blockrun fly`` for one `LiveRuntime`."""

    def __init__(self, rt: Any) -> None:
        self.rt = rt
        self.clients: list[_Client] = []
        self.controller: _Client | None = None
        self.loop: asyncio.AbstractEventLoop | None = None
        self.started = False
        rt.add_listener(self._from_runtime)

    # runtime thread -> event loop
    def _from_runtime(self, kind: str, msg: dict) -> None:
        if kind == "plan":   # a restart compiled a new plan: every client gets a fresh hello
            kind, msg = "hello", hello(self.rt, "watch")   # built here, while the runtime waits
        loop = self.loop
        if loop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(self._fan_out, kind, msg)
            except RuntimeError:  # the loop is closing
                pass

    def _fan_out(self, kind: str, msg: dict) -> None:
        if kind == "frame":
            text = json.dumps(msg, allow_nan=False)
            for c in self.clients:
                c.frame = text
                c.wake.set()
        else:               # status, hello: each with the recipient's own role
            for c in self.clients:
                self._queue(c, dict(msg, role=c.role))

    def _queue(self, c: _Client, msg: dict) -> None:
        c.queue.append(json.dumps(msg, allow_nan=False))
        c.wake.set()

    async def endpoint(self, ws: Any) -> None:
        if self.loop is None:
            self.loop = asyncio.get_running_loop()
        await ws.accept()
        role = "control" if self.controller is None else "watch"
        c = _Client(ws, role)
        self.clients.append(c)
        if role == "control":
            self.controller = c
        self._queue(c, hello(self.rt, role))
        self._queue(c, dict(self.rt.status(), role=role))
        if self.rt.latest_frame is not None:
            c.frame = json.dumps(self.rt.latest_frame, allow_nan=False)
        if role == "control":
            self._took_control()
        sender = asyncio.create_task(self._sender(c))
        try:
            await self._receiver(c)
        finally:
            sender.cancel()
            self.clients.remove(c)
            if self.controller is c:
                self.controller = None
                self.rt.release()
                if self.clients:
                    heir = min(self.clients, key=lambda x: x.joined)
                    heir.role = "control"
                    self.controller = heir
                    self._queue(heir, dict(self.rt.status(), role="control",
                                           message="you control the flight now"))

    def _took_control(self) -> None:
        self.rt.ping()
        if not self.started:  # the flight starts when its first pilot connects
            self.started = True
            self.rt.submit("resume")

    async def _sender(self, c: _Client) -> None:
        from starlette.websockets import WebSocketDisconnect
        try:
            while True:
                await c.wake.wait()
                c.wake.clear()
                while c.queue:
                    await c.ws.send_text(c.queue.pop(0))
                if c.frame is not None:
                    text, c.frame = c.frame, None
                    await c.ws.send_text(text)
        except (WebSocketDisconnect, RuntimeError, OSError):
            return

    async def _receiver(self, c: _Client) -> None:
        from starlette.websockets import WebSocketDisconnect
        while True:
            try:
                event = await c.ws.receive()
            except (WebSocketDisconnect, RuntimeError):
                return
            if event["type"] == "websocket.disconnect":
                return
            data = event.get("text") if event.get("text") is not None else event.get("bytes")
            try:
                await self._handle(c, data)
            except ProtocolError as exc:
                self._refuse(c, exc.code, exc.message)

    def _refuse(self, c: _Client, code: str, message: str) -> None:
        c.errors += 1
        now = time.monotonic()
        if code != "rate_limited" or now - c.last_error_frame >= ERROR_FRAME_INTERVAL_S:
            c.last_error_frame = now
            self._queue(c, {"type": "error", "code": code, "message": message, "count": c.errors})

    async def _handle(self, c: _Client, data: Any) -> None:
        if not c.rate.allow():
            raise ProtocolError("rate_limited", f"more than {protocol.MAX_RATE} messages per second; "
                                                "this one was dropped")
        msg = protocol.parse(data)
        kind = msg["type"]
        if kind == "ping":
            if c is self.controller:
                self.rt.ping()
            return
        if c is not self.controller:
            raise ProtocolError("read_only", "this page watches the flight; another page controls it")
        rt = self.rt
        if kind == "input":
            try:
                rt.set_input(msg["name"], msg["value"])
            except ValueError as exc:
                raise ProtocolError("bad_message", str(exc)) from None
            return
        rt.ping()
        if kind == "control":
            fut = rt.submit(msg["action"])
        elif kind == "speed":
            fut = rt.submit("speed", float(msg["value"]))
        else:
            fut = rt.submit("restart", msg["params"])
        try:
            await asyncio.wrap_future(fut)
        except DiagramError as exc:
            raise ProtocolError("bad_param", exc.format()) from None
        except ValueError as exc:
            raise ProtocolError("bad_message", str(exc)) from None


def page_response(request: Any) -> Any:
    from starlette.responses import HTMLResponse
    index = STATIC / "index.html"
    if not index.is_file():
        return HTMLResponse("<!doctype html><title>blockrun fly</title><p>The live page is not installed.</p>")
    return HTMLResponse(index.read_text(encoding="utf-8"), headers={"Cache-Control": "no-store"})


def make_app(rt: Any, guard: Any) -> Any:
    """The Starlette app of ``blockrun fly`` for runtime `rt`."""
    from .server import create_app
    hub = FlyHub(rt)

    def info(request: Any) -> Any:  # for scripts and tests: the flight's state as JSON
        from starlette.responses import JSONResponse, PlainTextResponse
        why = guard.check_http(request)
        if why is not None:
            return PlainTextResponse(why + "\n", status_code=403)
        return JSONResponse({"status": rt.status(), "frame": rt.latest_frame, "clients": len(hub.clients)})

    from starlette.routing import Route
    app = create_app(STATIC, guard=guard, page=page_response, routes=[Route("/state", info)],
                     websockets={"/ws": hub.endpoint})
    app.state.hub = hub
    return app


# -- the command ---------------------------------------------------------------------------------------


def run_fly(args: Any) -> int:
    """``blockrun fly DIAGRAM.yaml [options]``: see docs/live.md. Returns the exit code."""
    from ...format.diagram import load
    from ..runner import EXIT_OK, EXIT_RUNTIME
    from .flights import FlightRecorder
    from .runtime import LiveRuntime
    from .server import Guard, LocalServer, bind_socket, require_live
    require_live()
    from ...output.parquet import check_format_available
    check_format_available(args.format, "--format csv (the default)")
    cmd = Location("<command line>")
    speed = number(args.speed, "--speed")
    if not 0.1 <= speed <= 10:
        raise DiagramError(f"--speed {args.speed}: must be from 0.1 to 10", cmd)
    failsafe = number(args.failsafe, "--failsafe")
    if not 0 < failsafe <= 60:
        raise DiagramError(f"--failsafe {args.failsafe}: must be more than 0 and at most 60 seconds", cmd,
                           hint="the default is 0.5 s, like an RC receiver's failsafe")
    d = load(args.diagram)
    sets, t_end, dt = parse_sets(args.sets), number(args.t_end, "--t-end"), number(args.dt, "--dt")
    guard = Guard(args.host)
    sock = bind_socket(args.host, args.port)  # before anything is recorded: a busy port leaves no folder
    try:
        out = Path(args.out) if args.out else Path("out") / f"{d.name}-live"
        recorder = FlightRecorder(out, diagram_arg=str(args.diagram), fmt=args.format)
        logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, stream=sys.stderr,
                            format="%(name)s: %(message)s")
        rt = LiveRuntime(d, params=sets, backend=args.backend, speed=speed, t_end=t_end, dt=dt,
                         solver=args.solver, recorder=recorder, failsafe_s=failsafe)
    except BaseException:
        sock.close()
        raise
    for path in rt.switched:
        print(f"note: {path} reads its script in batch runs; for this live flight it takes the sticks "
              f"of the page (as with --set {path}.source=input)", file=sys.stderr)
    try:
        server = LocalServer(make_app(rt, guard), host=args.host, token=guard.token, sock=sock)
    except BaseException:
        rt.stop()
        sock.close()
        raise
    print(server.url, flush=True)
    if guard.token is not None:
        print(f"note: --host {args.host} is reachable from other machines: the page and its WebSocket need "
              "the token in this URL", file=sys.stderr)
    rt.start(paused=True)
    if args.open:
        webbrowser.open(server.url)
    try:
        server.run()
    finally:
        rt.stop()
        server.sock.close()
    n = len(rt.flights)
    why = f" (stopped by {server.signals[0]})" if server.signals else ""
    print(f"{d.name}: {n} flight{'s' * (n != 1)} recorded in {out}/{why}", file=sys.stderr)
    if rt.error is not None:
        return EXIT_RUNTIME
    return EXIT_OK
