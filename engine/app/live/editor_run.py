"""Running the edited diagram from the editor page, and opening it in ``blockrun fly``.

`run_diagram` is one run of ``blockrun run DIAGRAM.yaml --plot`` made with the runner's own
`run_plan` (the same simulation, recording, output folder ``out/<name>/`` and run.json), on the
diagram as edited (saved or not), stopped at a time limit or by the page's Stop. It answers
with how the run ended (a runtime fault: the engine's located message) and what it drew: the
diagram's ``plots:`` figures as PNG (engine/output/plotting.py), or, without a plots section
(or without matplotlib), each record column thinned to at most MAX_POINTS points for the page's
own charts.

`FlyLauncher` starts ``blockrun fly DIAGRAM.yaml --port 0`` as the command line does, in a
subprocess bound to 127.0.0.1, reads the URL it prints first (a bounded wait) and points every
later request at the same server while it runs the same file; it stops it with the editor.
"""
from __future__ import annotations

import base64
import shlex
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np

from ...base.errors import DiagramError, OutputError
from ..runoptions import RunOptions

#: The longest a run from the page may take [s] (then it stops, as Ctrl-C stops `blockrun run`).
RUN_LIMIT_S = 120.0
#: The most points of a signal sent to the page's charts.
MAX_POINTS = 800
#: The longest wait for `blockrun fly` to print its URL, and to stop [s].
FLY_START_S = 60.0
FLY_STOP_S = 30.0


#: The backends the page offers: those of ``blockrun run --backend``.
RUN_BACKENDS = ("fused", "auto", "interpreted", "numba", "c")


def run_args(shown: str, backend: str = "fused") -> RunOptions:
    """The runner's options of ``blockrun run DIAGRAM --plot --quiet [--backend B]`` (the rest their defaults)."""
    return RunOptions(diagram=shown, backend=backend, quiet=True, plot=True, plot_format="png")


def run_choices(body: dict) -> tuple[str | None, str]:
    """The page's run settings checked as ``blockrun run`` checks ``--t-end`` and ``--backend``:
    (t_end as typed, None for the file's; the backend). A bad one raises the CLI's DiagramError."""
    from ..cmdline import number
    from ...base.errors import Location
    t_end = body.get("t_end")
    t_end = None if t_end is None or (isinstance(t_end, str) and not t_end.strip()) else str(t_end).strip()
    value = number(t_end, "--t-end")
    if value is not None and not value >= 0:
        raise DiagramError(f"--t-end {t_end!r}: t_end must be >= 0", Location("<editor>"),
                           hint="the end time in seconds, e.g. 1.0; empty runs to the file's simulation.t_end")
    backend = body.get("backend") or "fused"
    if backend not in RUN_BACKENDS:
        raise DiagramError(f"--backend {backend!r} is not one of {', '.join(RUN_BACKENDS)}", Location("<editor>"),
                           hint="fused (generated code) is the page's default; auto runs C where a compiler is found; numba and c need their extras")
    return t_end, str(backend)


def run_diagram(d: Any, plan: Any, shown: str, requested: list[str], out: Path | None = None,
                limit_s: float = RUN_LIMIT_S, backend: str = "fused") -> dict:
    """One run of the compiled `plan` of diagram `d` into `out` (default ``out/<name>/``) on
    `backend`; `requested` stops it when something is put in it (the time limit does so itself)."""
    from .. import runner
    from ...base.names import path_inside
    from ...output import outdir
    args = run_args(shown, backend)
    try:
        runner.check_output_size(d, [plan], args)
        out = out or path_inside("out", d.name, "the output folder")
        folder = outdir.prepare(out)
    except DiagramError as exc:
        return {"status": "refused", "message": exc.format()}
    timer = threading.Timer(limit_s, lambda: requested.append(f"the editor's time limit of {limit_s:g} s"))
    timer.daemon = True
    timer.start()
    try:
        outcome = runner.run_plan(args, d, plan, folder.work, requested)
        if outcome.write_error is not None:
            return {"status": "failed", "message": outcome.write_error.format()}
        shown_results = _results(d, plan, outcome, folder.work)
        folder.commit()
    except OutputError as exc:
        return {"status": "failed", "message": exc.format()}
    except DiagramError as exc:   # the backend cannot run it (numba or a C compiler missing, code too large)
        return {"status": "refused", "message": exc.format()}
    finally:
        timer.cancel()
        folder.discard()
    info = outcome.info
    return {"status": outcome.status, "message": outcome.message, "t_final": info.get("t_final"),
            "steps": info.get("steps"), "wall_s": round(outcome.wall, 3), "out": str(out), **shown_results}


def _results(d: Any, plan: Any, outcome: Any, work: Path) -> dict:
    """The figures of the run as PNG data URLs, or its record columns for the page's charts."""
    from ...output.plotting import read_signals
    if not len(outcome.rec):
        return {"figures": [], "charts": [], "note": "nothing was recorded"}
    signals = read_signals(work / "signals.csv")
    signals.units = dict(outcome.info["units"])
    note = ""
    if d.plots:
        try:
            return {"figures": _figures(d, plan, signals, work), "charts": []}
        except DiagramError as exc:   # matplotlib is not installed: the page draws the signals itself
            note = f"{exc.message} ({exc.hint}): the record signals are shown instead of the plots"
    return {"figures": [], "charts": charts(signals), "note": note}


def _figures(d: Any, plan: Any, signals: Any, work: Path) -> list[dict]:
    from ...output.plotting import plot_run
    paths = plot_run(d.plots, signals, work, "png", plan.name)
    return [{"name": p.stem, "png": "data:image/png;base64," + base64.b64encode(p.read_bytes()).decode("ascii")}
            for p in paths]


def charts(signals: Any) -> list[dict]:
    """Each record column (each element of a vector one) against time, thinned to MAX_POINTS."""
    n = len(signals.time)
    pick = np.unique(np.linspace(0, n - 1, min(n, MAX_POINTS)).round().astype(int)) if n else np.zeros(0, int)
    out = []
    for name in signals.columns:
        values, labels = signals.get(name)
        finite = values[pick]
        out.append({"column": name, "unit": signals.unit(name), "labels": labels,
                    "time": [float(t) for t in signals.time[pick]],
                    "values": [[float(v) if np.isfinite(v) else None for v in finite[:, j]]
                               for j in range(finite.shape[1])]})
    return out


def fly_command(shown: str) -> str:
    return f"blockrun fly {shlex.quote(shown)}"


class FlyLauncher:
    """``blockrun fly`` for the editor's diagram: started on request, one at a time, stopped with the editor."""

    def __init__(self, path: str, shown: str) -> None:
        self.path, self.shown = path, shown
        self.proc: subprocess.Popen | None = None
        self.url = ""
        self.digest: str | None = None
        self.errors: list[str] = []

    def open(self, digest: str | None) -> dict:
        """The URL of a fly server running the file as saved (`digest` its SHA-256), started if needed."""
        if self.proc is not None and self.proc.poll() is None and digest == self.digest:
            return {"url": self.url, "started": False, "command": fly_command(self.shown)}
        self.stop()
        from ..runner import EXIT_OK
        self.errors = []
        self.proc = subprocess.Popen([sys.executable, "-m", "blockrun.engine.app.cli", "fly", self.path, "--port", "0"],
                                     stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)
        proc = self.proc
        threading.Thread(target=lambda: self.errors.extend(proc.stderr), daemon=True).start()
        first: list[str] = []
        printed = threading.Event()

        def read_stdout() -> None:  # the first line is the URL; the rest is read so the pipe never fills
            for line in proc.stdout:
                if not first:
                    first.append(line)
                    printed.set()
            printed.set()
        threading.Thread(target=read_stdout, daemon=True).start()
        printed.wait(FLY_START_S)
        line = first[0].strip() if first else ""
        if not line.startswith("http://"):
            code = self.stop()
            why = "".join(self.errors).strip() or f"no URL within {FLY_START_S:g} s"
            return {"url": "", "command": fly_command(self.shown),
                    "message": f"blockrun fly did not start{'' if code in (None, EXIT_OK) else f' (exit {code})'}:\n{why}"}
        self.url, self.digest = line, digest
        return {"url": self.url, "started": True, "command": fly_command(self.shown)}

    def stop(self) -> int | None:
        """Stop the fly server (Ctrl-C, as a person would; killed if it has not ended in FLY_STOP_S)."""
        proc, self.proc, self.url = self.proc, None, ""
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(FLY_STOP_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(FLY_STOP_S)
        return proc.returncode
