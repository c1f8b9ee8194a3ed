"""The local web server shared by the live apps (``blockrun fly``, the editor): a small
Starlette app factory and a uvicorn runner, with the safety rules in one place.

    app = create_app(static_dir, routes=[...], websockets={"/ws": endpoint}, guard=guard)
    server = LocalServer(app, host="127.0.0.1", port=0, token=guard.token)
    print(server.url, flush=True)       # the real port, the token in the URL
    server.run()                        # until SIGINT/SIGTERM (uvicorn's graceful shutdown)

Safety (docs/live.md):
- bind 127.0.0.1 by default; a non-loopback host needs a random token (`secrets.token_urlsafe`),
  given as ``?token=...`` on the page and WebSocket URLs; without it the page answers 403 and the
  WebSocket is closed (code 1008). The static files (the page's scripts and styles, the same
  for everybody) are served without it.
- on a loopback bind, the Host header must be a loopback name (defeats DNS rebinding);
- a WebSocket's Origin, when sent (browsers always send it), must be the page's own origin
  (``http://`` + the Host header): another site open in the same browser cannot connect.
"""
from __future__ import annotations

import contextlib
import ipaddress
import secrets
import signal
import socket
import threading
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from ...base.errors import DiagramError, Location

INSTALL_HINT = "install the live extra: pip install 'blockrun[live]'"
#: Largest WebSocket message uvicorn accepts at all [bytes] (the apps refuse far smaller ones
#: with an error frame; this bounds what a client can make the server read).
WS_MAX_SIZE = 64 * 1024
LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1", "[::1]"}


def require_live() -> None:
    """Raise DiagramError with the install hint when the server stack is missing."""
    missing = []
    for mod in ("starlette", "uvicorn", "websockets"):
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod)
    if missing:
        raise DiagramError(f"the live server needs {', '.join(missing)}", Location("<command line>"),
                           hint=INSTALL_HINT)


def is_loopback(host: str) -> bool:
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class Guard:
    """The token and Host/Origin rules of one server."""

    def __init__(self, host: str, token: str | None = None) -> None:
        self.host = host
        self.loopback = is_loopback(host)
        self.token = token if token is not None else (None if self.loopback else secrets.token_urlsafe(24))

    def token_ok(self, given: str | None) -> bool:
        if self.token is None:
            return True
        return given is not None and secrets.compare_digest(given.encode(), self.token.encode())

    def host_ok(self, host_header: str | None) -> bool:
        if not self.loopback:
            return True
        if not host_header:
            return False
        name = host_header.rsplit(":", 1)[0] if not host_header.endswith("]") else host_header
        return name in LOOPBACK_NAMES or is_loopback(name)

    def origin_ok(self, origin: str | None, host_header: str | None) -> bool:
        if origin is None:  # not a browser (a test client, a script): the token rule still holds
            return True
        return host_header is not None and origin in (f"http://{host_header}", f"https://{host_header}")

    def check_http(self, request: Any) -> str | None:
        """None when the request may have the page, else why not."""
        if not self.host_ok(request.headers.get("host")):
            return "this server answers only on a loopback address"
        if not self.token_ok(request.query_params.get("token")):
            return "missing or wrong token: use the URL blockrun printed"
        return None

    def check_ws(self, ws: Any) -> str | None:
        """None when the WebSocket may connect, else why not."""
        host = ws.headers.get("host")
        if not self.host_ok(host):
            return "loopback only"
        if not self.origin_ok(ws.headers.get("origin"), host):
            return "cross-origin connection refused"
        if not self.token_ok(ws.query_params.get("token")):
            return "missing or wrong token"
        return None


def create_app(static_dir: Path | None, *, guard: Guard, page: Callable[[Any], Any] | None = None,
               routes: Iterable[Any] = (), websockets: dict[str, Callable[[Any], Any]] | None = None,
               on_startup: Iterable[Callable[[], Any]] = (), on_shutdown: Iterable[Callable[[], Any]] = ()) -> Any:
    """A Starlette app: `page` at ``/`` (token checked), the static files at ``/static``, the
    app's own `routes`, and each WebSocket endpoint of `websockets` behind the guard (a refused
    one is closed with code 1008 before it is accepted)."""
    from starlette.applications import Starlette
    from starlette.responses import PlainTextResponse
    from starlette.routing import Mount, Route, WebSocketRoute
    from starlette.staticfiles import StaticFiles

    def guarded_page(request: Any) -> Any:
        why = guard.check_http(request)
        if why is not None:
            return PlainTextResponse(why + "\n", status_code=403)
        return page(request)

    def guarded_ws(endpoint: Callable[[Any], Any]) -> Callable[[Any], Any]:
        async def run(ws: Any) -> None:
            why = guard.check_ws(ws)
            if why is not None:
                await ws.close(code=1008, reason=why)
                return
            await endpoint(ws)
        return run

    all_routes = list(routes)
    if page is not None:
        all_routes.insert(0, Route("/", guarded_page))
    for path, endpoint in (websockets or {}).items():
        all_routes.append(WebSocketRoute(path, guarded_ws(endpoint)))
    if static_dir is not None and Path(static_dir).is_dir():
        all_routes.append(Mount("/static", app=StaticFiles(directory=str(static_dir)), name="static"))

    @contextlib.asynccontextmanager
    async def lifespan(app: Any) -> Any:
        for fn in on_startup:
            await _maybe_await(fn())
        try:
            yield
        finally:
            for fn in on_shutdown:
                await _maybe_await(fn())

    return Starlette(routes=all_routes, lifespan=lifespan)


async def _maybe_await(v: Any) -> None:
    if hasattr(v, "__await__"):
        await v


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket (port 0: a free one), or DiagramError saying why not."""
    family = socket.AF_INET6 if ":" in host.strip("[]") else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host.strip("[]"), port))
        sock.listen(128)
    except OSError as exc:
        sock.close()
        hint = "--port 0 picks a free port" if exc.errno in (98, 48) else "check --host and --port"
        raise DiagramError(f"--host {host} --port {port}: cannot listen ({exc.strerror})", Location("<command line>"),
                           hint=hint) from None
    sock.set_inheritable(True)
    return sock


def serve(server: "LocalServer", open_page: bool = False) -> None:
    """Print the page's URL (the first line on stdout), open it in the default browser if asked,
    and serve until SIGINT/SIGTERM; the socket is closed after."""
    import webbrowser
    print(server.url, flush=True)
    if open_page:
        webbrowser.open(server.url)
    try:
        server.run()
    finally:
        server.sock.close()


class LocalServer:
    """uvicorn serving `app` on a socket bound at construction (so `url` has the real port
    before anything is served). `run()` serves in this thread until SIGINT/SIGTERM (the signal
    is recorded in `signals`, not re-raised) or `stop()`; `start()` serves in a thread."""

    def __init__(self, app: Any, host: str = "127.0.0.1", port: int = 0, token: str | None = None,
                 sock: socket.socket | None = None) -> None:
        import uvicorn

        self.host = host
        self.sock = sock if sock is not None else bind_socket(host, port)
        self.port = self.sock.getsockname()[1]
        self.token = token
        config = uvicorn.Config(app, log_level="warning", ws_max_size=WS_MAX_SIZE, lifespan="on",
                                timeout_graceful_shutdown=3, ws="websockets-sansio"
                                if _has_sansio() else "websockets")
        self.server = _Server(config)
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's URL (with the token when there is one)."""
        host = self.host if ":" not in self.host or self.host.startswith("[") else f"[{self.host}]"
        shown = "127.0.0.1" if host in ("0.0.0.0",) else host
        return f"http://{shown}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    @property
    def signals(self) -> list[str]:
        return [signal.Signals(s).name for s in self.server.captured]

    def run(self) -> None:
        self.server.run(sockets=[self.sock])

    def start(self) -> "LocalServer":
        self._thread = threading.Thread(target=self.run, name="blockrun-server", daemon=True)
        self._thread.start()
        return self

    def wait_started(self, timeout: float = 10.0) -> bool:
        import time
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self.server.started:
            time.sleep(0.005)
        return self.server.started

    def stop(self, timeout: float = 10.0) -> None:
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout)
        self.sock.close()


def _has_sansio() -> bool:
    try:
        import uvicorn.protocols.websockets.websockets_sansio_impl  # noqa: F401
    except ImportError:
        return False
    return True


class _Server:  # a thin wrapper: uvicorn.Server whose signal capture does not re-raise
    def __new__(cls, config: Any) -> Any:
        import uvicorn

        class Server(uvicorn.Server):
            captured: list[int]

            @contextlib.contextmanager
            def capture_signals(self) -> Iterator[None]:
                # uvicorn re-raises a captured SIGINT/SIGTERM after its shutdown, which would
                # kill the process before the app has finished its recording: record it instead.
                self.captured = []
                if threading.current_thread() is not threading.main_thread():
                    yield
                    return

                def on_signal(sig: int, frame: Any) -> None:
                    self.captured.append(sig)
                    if self.should_exit and sig == signal.SIGINT:
                        self.force_exit = True
                    self.should_exit = True
                old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
                try:
                    yield
                finally:
                    for s, h in old.items():
                        signal.signal(s, h)

        server = Server(config)
        server.captured = []
        return server
