"""``blockrun edit DIAGRAM.yaml``: the editor page and its JSON endpoints, served by the same
local server stack as ``blockrun fly`` (engine/app/live/server.py: loopback by default, a token
when exposed, Host and Origin checked).

Endpoints (each behind the guard; a POST's Origin, when sent, must be the page's own):
- ``GET  /api/model?level=SUB/INNER`` the level's model (engine/app/edit/model.py) and the state;
- ``GET  /api/palette`` every registered block type: family, name, summary;
- ``POST /api/apply {"ops": [...]}``  the ops through `edit.apply`, as ``blockrun edit --apply``
  does; a bad op is refused (nothing changed) with the engine's located message;
- ``POST /api/save {"allow_invalid": false}`` `edit.save`: refused when the diagram is invalid
  (unless allowed) or a file changed on disk since it was opened;
- ``POST /api/undo``, ``/api/redo`` the texts before/after an apply (`Workspace.snapshot`);
- ``POST /api/reload`` opens the files again from disk (the edits and their history dropped);
- ``POST /api/run`` runs the diagram as edited (editor_run.py) and answers with how the run ended
  and its figures or signals; ``POST /api/run/stop`` stops it;
- ``POST /api/fly`` starts ``blockrun fly`` on the saved file (or points to the one running);
- ``GET  /api/reference?type=T`` a block type's reference text (as ``blockrun blocks T``).
Every answer carries ``state``: whether the diagram is valid, the engine's message, what is
unsaved, whether undo/redo are possible. Requests are served one at a time (a lock).
"""
from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

from ...base.errors import DiagramError
from ..edit import Workspace, apply, save
from ..edit.model import level_model, palette, reference
from ..edit.workspace import OpError

STATIC = Path(__file__).with_name("static")
#: The largest request body the endpoints read [bytes].
MAX_BODY = 256 * 1024
#: Undo steps kept.
MAX_UNDO = 200


class EditSession:
    """One diagram opened for editing: its workspace, the engine's verdict on the current
    texts, and the undo/redo stacks of texts."""

    def __init__(self, path: str | Path, exposed: bool = False) -> None:
        from .editor_run import FlyLauncher
        self.path = str(path)
        self.lock = threading.Lock()
        self.exposed = exposed      # reachable from other machines (--host): fly is not started from the page
        self.run_lock = threading.Lock()
        self.stop_run: list[str] = []
        self.open()
        self.fly = FlyLauncher(self.path, self.ws.shown)

    def open(self) -> None:
        self.ws = Workspace(self.path)
        self.undo_stack: list[dict[str, str]] = []
        self.redo_stack: list[dict[str, str]] = []
        self.validate()

    def validate(self) -> None:
        """Compile the edited diagram as `blockrun validate` does; keep the plan for the port
        types (the last good plan when this one fails) and the error."""
        from ...plan.compiler import compile
        started = time.perf_counter()
        self.error: DiagramError | None = None
        try:
            self.plan = compile(self.ws.load())
        except DiagramError as exc:
            self.error = exc
            self.plan = None
        self.validate_ms = (time.perf_counter() - started) * 1000

    def state(self) -> dict:
        return {"valid": self.error is None, "error": self.error.format() if self.error else "",
                "unsaved": [d.shown for d in self.ws.changed()], "can_undo": bool(self.undo_stack),
                "can_redo": bool(self.redo_stack), "file": self.ws.shown, "validate_ms": round(self.validate_ms, 1)}

    def model(self, level: str) -> dict:
        chain = tuple(p for p in level.split("/") if p) if level else ()
        try:
            body = level_model(self.ws, chain, self.plan, self.error)
        except OpError as exc:
            raise DiagramError(exc.message, hint=exc.hint) from None
        except DiagramError:
            if chain:
                raise
            body, chain = None, ()   # the file does not load at all: the page shows only its error
        return {"model": body, "state": self.state(), "crumbs": _crumbs(chain)}

    def apply(self, ops: Any, refuse_invalid: bool = False) -> dict:
        """Apply `ops` (a bad op raises DiagramError, nothing changed). With `refuse_invalid`
        (a wire dropped on a port), a result the engine refuses is undone and its message
        returned as ``refused``, unless the diagram was already invalid in the same way."""
        before, old_error = self.ws.snapshot(), self.error
        result = apply(self.ws, ops, source="<editor>", validate=False)
        for key, doc in self.ws.docs.items():  # a file first opened by these ops: its text before them
            before.setdefault(key, doc.original)
        if self.ws.snapshot() == before:
            return {"changed": []}
        self.validate()
        if refuse_invalid and self.error is not None and (old_error is None or old_error.format() != self.error.format()):
            refused = self.error.format()
            self.ws.restore(before)
            self.validate()
            return {"changed": [], "refused": refused}
        self.undo_stack = (self.undo_stack + [before])[-MAX_UNDO:]
        self.redo_stack.clear()
        return {"changed": result.changed, "notes": result.notes}

    def step(self, undo: bool) -> bool:
        source, target = (self.undo_stack, self.redo_stack) if undo else (self.redo_stack, self.undo_stack)
        if not source:
            return False
        target.append(self.ws.snapshot())
        self.ws.restore(source.pop())
        self.validate()
        return True

    def save(self, allow_invalid: bool) -> dict:
        if self.error is not None and not allow_invalid:
            return {"saved": [], "refused": "invalid",
                    "message": self.error.format() + "\nthe diagram is invalid, so nothing was saved "
                                                     "(Save anyway saves it as it is)"}
        try:
            written = save(self.ws, allow_invalid=True)
        except DiagramError as exc:
            return {"saved": [], "refused": "changed_on_disk", "message": exc.format()}
        except OSError as exc:  # a full disk, a read-only folder: the edits stay in the page
            return {"saved": [], "refused": "write_failed",
                    "message": f"cannot save: {exc.strerror or exc} ({exc.filename or self.ws.shown})"}
        return {"saved": [d.shown for d in written], "refused": "", "message": ""}


    def run(self, choices: dict | None = None) -> dict:
        """Run the diagram as edited (editor_run.run_diagram), one run at a time, with the page's
        `choices` (``t_end``: empty for the file's, ``backend``), checked as ``blockrun run``'s
        options; the session's lock is held only while the texts are compiled, so the page stays
        usable during the run."""
        from ..cmdline import number
        from ...plan.compiler import compile
        from .editor_run import run_choices, run_diagram
        try:
            t_end, backend = run_choices(choices or {})
        except DiagramError as exc:
            return {"status": "refused", "message": exc.format()}
        if not self.run_lock.acquire(blocking=False):
            return {"status": "busy", "message": "a run is going already (Stop stops it)"}
        try:
            with self.lock:
                try:
                    d = self.ws.load()
                    plan = compile(d, t_end=number(t_end, "--t-end"))
                except DiagramError as exc:
                    return {"status": "invalid", "message": exc.format() + "\nthe diagram is invalid, so it cannot run"}
                self.stop_run = []
                stop = self.stop_run
            return run_diagram(d, plan, self.ws.shown, stop, backend=backend)
        finally:
            self.run_lock.release()

    def stop(self) -> dict:
        running = self.run_lock.locked()
        if running:
            self.stop_run.append("Stop on the editor page")
        return {"stopping": running}

    def open_fly(self) -> dict:
        """`blockrun fly` on the file as saved: started (or the one running pointed to), unless the
        page has unsaved edits or the editor is reachable from other machines (then the command)."""
        from .editor_run import fly_command
        command = fly_command(self.ws.shown)
        if self.exposed:
            return {"url": "", "command": command,
                    "message": "this editor is reachable from other machines, and blockrun fly started from it "
                               "would listen on 127.0.0.1 only: run it yourself where you want it:\n" + command}
        unsaved = [d.shown for d in self.ws.changed()]
        if unsaved:
            return {"url": "", "command": command,
                    "message": f"unsaved edits in {', '.join(unsaved)}: blockrun fly flies the file as saved, "
                               "so save first (or run it yourself: " + command + ")"}
        if self.error is not None:
            return {"url": "", "command": command, "message": self.error.format() + "\nthe diagram is invalid, so it cannot fly"}
        return self.fly.open("".join(d.digest for d in self.ws.docs.values()))

    def close(self) -> None:
        """Stop what the session started: a run from the page, the fly server."""
        self.stop()
        self.fly.stop()


def _crumbs(chain: tuple[str, ...]) -> list[dict]:
    out = [{"name": "top", "level": ""}]
    for i, name in enumerate(chain):
        out.append({"name": name, "level": "/".join(chain[:i + 1])})
    return out


def page_response(request: Any) -> Any:
    from starlette.responses import HTMLResponse
    return HTMLResponse((STATIC / "edit.html").read_text(encoding="utf-8"), headers={"Cache-Control": "no-store"})


def make_app(session: EditSession, guard: Any) -> Any:
    """The Starlette app of ``blockrun edit`` for `session`."""
    from starlette.responses import JSONResponse
    from starlette.routing import Route
    from .server import create_app

    def refused(why: str, status: int = 403) -> Any:
        return JSONResponse({"error": why}, status_code=status)

    async def body_of(request: Any) -> Any:
        data = await request.body()
        if len(data) > MAX_BODY:
            raise ValueError(f"the request is larger than {MAX_BODY} bytes")
        return json.loads(data or b"{}")

    def endpoint(handler: Any, post: bool, lock: bool = True) -> Any:
        async def run(request: Any) -> Any:
            from starlette.concurrency import run_in_threadpool
            why = guard.check_http(request)
            if why is None and post and not guard.origin_ok(request.headers.get("origin"), request.headers.get("host")):
                why = "cross-origin request refused"
            if why is not None:
                return refused(why)
            try:
                body = await body_of(request) if post else {}
            except (ValueError, UnicodeDecodeError) as exc:
                return refused(f"bad request: {exc}", 400)
            if not isinstance(body, dict):
                return refused("bad request: the body must be a JSON object", 400)

            def locked() -> Any:
                if not lock:   # the handler takes the session's lock itself, for as long as it needs it
                    return handler(request, body)
                with session.lock:
                    return handler(request, body)
            return JSONResponse(await run_in_threadpool(locked))
        return run

    def level_of(request: Any, body: dict) -> str:
        return str(body.get("level", request.query_params.get("level", "")))

    def with_model(request: Any, body: dict, extra: dict) -> dict:
        try:
            return {**extra, **session.model(level_of(request, body))}
        except DiagramError as exc:  # the level is gone (its subsystem deleted, renamed): the top
            return {**extra, **session.model(""), "note": exc.message}

    def get_model(request: Any, body: dict) -> dict:
        return with_model(request, body, {})

    def post_apply(request: Any, body: dict) -> dict:
        try:
            extra = session.apply(body.get("ops"), bool(body.get("refuse_invalid")))
        except DiagramError as exc:
            extra = {"refused": exc.format()}
        return with_model(request, body, extra)

    def post_save(request: Any, body: dict) -> dict:
        return with_model(request, body, session.save(bool(body.get("allow_invalid"))))

    def post_step(undo: bool) -> Any:
        return lambda request, body: with_model(request, body, {"done": session.step(undo)})

    def post_reload(request: Any, body: dict) -> dict:
        session.open()
        return with_model(request, body, {})

    routes = [Route("/api/model", endpoint(get_model, False), methods=["GET"]),
              Route("/api/palette", endpoint(lambda request, body: {"blocks": palette()}, False), methods=["GET"]),
              Route("/api/apply", endpoint(post_apply, True), methods=["POST"]),
              Route("/api/save", endpoint(post_save, True), methods=["POST"]),
              Route("/api/undo", endpoint(post_step(True), True), methods=["POST"]),
              Route("/api/redo", endpoint(post_step(False), True), methods=["POST"]),
              Route("/api/reload", endpoint(post_reload, True), methods=["POST"]),
              Route("/api/run", endpoint(lambda request, body: {"run": session.run(body)}, True, lock=False),
                    methods=["POST"]),
              Route("/api/run/stop", endpoint(lambda request, body: session.stop(), True, lock=False),
                    methods=["POST"]),
              Route("/api/fly", endpoint(lambda request, body: {"fly": session.open_fly()}, True), methods=["POST"]),
              Route("/api/reference", endpoint(lambda request, body: reference(request.query_params.get("type", "")),
                                               False), methods=["GET"])]
    app = create_app(STATIC, guard=guard, page=page_response, routes=routes)
    app.state.session = session
    return app


def run_editor(args: Any) -> int:
    """``blockrun edit DIAGRAM.yaml [--port N] [--host H] [--open]``: serve the editor page until
    Ctrl-C (docs/editor.md). Returns the exit code."""
    import sys
    from ..runner import EXIT_OK
    from .server import Guard, LocalServer, bind_socket, require_live, serve
    require_live()
    guard = Guard(args.host)
    session = EditSession(args.diagram, exposed=guard.token is not None)
    server = LocalServer(make_app(session, guard), host=args.host, token=guard.token,
                         sock=bind_socket(args.host, args.port))
    if guard.token is not None:
        print(f"note: --host {args.host} is reachable from other machines: the page needs the token in its URL",
              file=sys.stderr)
    if session.error is not None:
        print(f"note: the diagram does not validate yet:\n{session.error.format()}", file=sys.stderr)
    try:
        serve(server, args.open)
    finally:
        session.close()
    unsaved = [d.shown for d in session.ws.changed()]
    if unsaved:
        print(f"note: unsaved edits dropped in {', '.join(unsaved)}", file=sys.stderr)
    return EXIT_OK

