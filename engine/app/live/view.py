"""``blockrun view OUTDIR``: a recorded run (batch or live, CSV or Parquet) played in the live
page's 3D view and charts, with a time slider, play/pause and playback speed; ``--html FILE``
writes one self-contained HTML file instead (data, scripts, styles and the vendored libraries
inlined) that plays from a ``file://`` URL with no server and no network.

The page plays a *recording* (see ``static/player.js``): the run's samples thinned to at most
`PLAYBACK_HZ`, its record columns and units, and the quadcopters to draw. A run's quadcopter is
drawn when its record has the columns ``x, y, z, phi, theta, psi`` (quad_fl's names; rotor
speeds ``omega1..omega4`` when recorded): a batch run records signals, not block states, so the
names are the contract. The arm lengths come from the run's params ``lx`` and ``ly``.
"""
from __future__ import annotations

import base64
import json
import re
import sys
import webbrowser
from pathlib import Path
from typing import Any

import numpy as np

from ...base.errors import DiagramError, Location

STATIC = Path(__file__).with_name("static")
#: Samples per second kept for playback (the page draws at most at the display's rate).
PLAYBACK_HZ = 100
POSE = ("x", "y", "z", "phi", "theta", "psi")
OMEGA = ("omega1", "omega2", "omega3", "omega4")
#: The page's ES modules, inlined by --html (vendored ones under their import-map names).
MODULES = ("app.js", "sticks.js", "gamepad.js", "hud.js", "charts.js", "scene.js", "player.js")


def _finite_list(a: np.ndarray) -> list:
    """Numbers as JSON can carry them: NaN/Inf become null (as in the live protocol)."""
    return [float(v) if np.isfinite(v) else None for v in a]


def recording(outdir: str | Path) -> dict:
    """The playback recording of the run in `outdir` (run.json and signals.*)."""
    from ...output.plotting import diagram_candidates, read_run
    info, sig = read_run(outdir)
    t = np.asarray(sig.time, dtype=float)
    keep = np.arange(len(t))
    if len(t) > 1:
        spacing = float(np.median(np.diff(t)))
        stride = max(1, int(round(1.0 / (PLAYBACK_HZ * spacing)))) if spacing > 0 else 1
        keep = np.unique(np.append(keep[::stride], len(t) - 1))
    columns, record = {}, []
    for name, v in sig.columns.items():
        v = np.asarray(v, dtype=float)
        parts = [(name, v)] if v.ndim == 1 else [(f"{name}[{i}]", v[:, i]) for i in range(v.shape[1])]
        for n, col in parts:
            columns[n] = _finite_list(col[keep])
            record.append({"name": n, "unit": sig.unit(n)})
    names = [r["name"] for r in record]
    quads, quad_columns = [], {}
    if all(n in columns for n in POSE):
        params = info.get("params") if isinstance(info.get("params"), dict) else {}
        quads.append({"path": "quad", "lx": _number(params.get("lx"), 0.2), "ly": _number(params.get("ly"), 0.25)})
        quad_columns["quad"] = {"position": list(POSE[:3]), "angles": list(POSE[3:]),
                                "omega": list(OMEGA) if all(n in columns for n in OMEGA) else None}
    return {"type": "recording", "diagram": str(info.get("name") or Path(outdir).name), "status": info.get("status"),
            "t": _finite_list(t[keep]), "record": record, "columns": columns, "quadcopters": quads,
            "quad_columns": quad_columns,
            "setpoint": {a: (f"{a}_d" if f"{a}_d" in names else None) for a in ("x", "y", "z", "psi")},
            "charts": _charts(info, names, diagram_candidates)}


def _number(v: Any, default: float) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else default


def _charts(info: dict, names: list[str], candidates: Any) -> list[list[str]]:
    """The diagram's time-plot panels when its file is still there, else one chart per column."""
    from .fly import default_charts
    for path in candidates(info):
        if path.is_file():
            try:
                from ...format.diagram import load
                return default_charts(load(path), names)
            except DiagramError:
                break      # the file changed since the run: fall back to the columns
    return [[n] for n in names[:8]]


# -- one self-contained HTML file ----------------------------------------------------------------------

_IMPORT = re.compile(r"""(\bfrom\s*|\bimport\s*\(\s*)(['"])\./([\w.]+\.js)\2""")


def _module_url(text: str) -> str:
    """A module's source as a data: URL, its relative imports renamed to import-map names
    ('./x.js' -> 'blockrun/x.js': a data: URL is no base for a relative one)."""
    text = _IMPORT.sub(lambda m: f"{m.group(1)}{m.group(2)}blockrun/{m.group(3)}{m.group(2)}", text)
    return "data:text/javascript;base64," + base64.b64encode(text.encode("utf-8")).decode("ascii")


def _script_json(value: Any) -> str:
    """JSON safe inside a <script> element."""
    return json.dumps(value, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def html(rec: dict) -> str:
    """The page with `rec`, its scripts, styles and libraries inlined: no request at all."""
    page = (STATIC / "index.html").read_text(encoding="utf-8")
    vendor = STATIC / "vendor"
    imports = {"three": _module_url((vendor / "three.module.js").read_text(encoding="utf-8")),
               "blockrun/three.core.js": _module_url((vendor / "three.core.js").read_text(encoding="utf-8")),
               "uplot": _module_url((vendor / "uPlot.esm.js").read_text(encoding="utf-8"))}
    for name in MODULES:
        imports[f"blockrun/{name}"] = _module_url((STATIC / name).read_text(encoding="utf-8"))
    css = ((vendor / "uPlot.min.css").read_text(encoding="utf-8") + "\n"
           + (STATIC / "style.css").read_text(encoding="utf-8"))
    page = page.replace('<link rel="stylesheet" href="static/vendor/uPlot.min.css">\n', "")
    page = page.replace('<link rel="stylesheet" href="static/style.css">', f"<style>\n{css}</style>")
    page = re.sub(r'<script type="importmap">.*?</script>',
                  lambda m: f'<script type="importmap">{_script_json({"imports": imports})}</script>', page,
                  flags=re.S)
    page = page.replace('<script type="module" src="static/app.js"></script>',
                        f"<script>window.BLOCKRUN_RECORDING = {_script_json(rec)};</script>\n"
                        "<script type=\"module\">import 'blockrun/app.js';</script>")
    page = page.replace("<title>blockrun fly</title>", f"<title>blockrun view · {rec['diagram']}</title>")
    if "static/" in re.sub(r"data:[^\"']*", "", page):
        raise RuntimeError("the self-contained page still refers to a static file")  # a page change not followed here
    return page


# -- the command ---------------------------------------------------------------------------------------

def run_view(args: Any) -> int:
    """``blockrun view OUTDIR [--html FILE] [--port N] [--host H] [--open]``. Returns the exit code."""
    rec = recording(args.outdir)
    if args.html:
        out = Path(args.html)
        try:
            out.write_text(html(rec), encoding="utf-8")
        except OSError as exc:
            raise DiagramError(f"cannot write {out}: {exc.strerror or exc}", Location("<command line>")) from None
        print(out)
        if args.open:
            webbrowser.open(out.resolve().as_uri())
        return 0
    from .server import Guard, LocalServer, create_app, require_live, serve
    require_live()
    from starlette.responses import HTMLResponse, JSONResponse, PlainTextResponse
    from starlette.routing import Route
    guard = Guard(args.host)
    body = json.dumps(rec, allow_nan=False)

    def page(request: Any) -> Any:
        text = (STATIC / "index.html").read_text(encoding="utf-8").replace("<body>", '<body data-mode="view">', 1)
        return HTMLResponse(text, headers={"Cache-Control": "no-store"})

    def data(request: Any) -> Any:
        why = guard.check_http(request)
        if why is not None:
            return PlainTextResponse(why + "\n", status_code=403)
        return JSONResponse(json.loads(body))

    app = create_app(STATIC, guard=guard, page=page, routes=[Route("/recording.json", data)])
    server = LocalServer(app, host=args.host, port=args.port, token=guard.token)
    serve(server, args.open)
    print(f"{rec['diagram']}: view closed", file=sys.stderr)
    return 0
