"""Figures of a run's recorded signals, drawn with matplotlib (an optional dependency).

A diagram's ``plots:`` section (checked by `blockrun.engine.format.plots`) declares the
figures; without one, every recorded column is drawn against time. Figures are built as
`matplotlib.figure.Figure` objects on the Agg canvas (no pyplot, no global backend
change, so embedding hosts keep their own backend) and saved as PNG, SVG or PDF.

matplotlib is imported only inside the functions here, never when the engine is imported:
``pip install 'blockrun[plot]'`` installs it.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..format.plots import PanelSpec, PlotSpec
from ..base.errors import DiagramError, Location
from ..base.names import path_inside

FORMATS = ("png", "svg", "pdf")
#: Units whose values are converted from the SI unit the engine computes in.
CONVERSIONS = {"deg": 180.0 / math.pi, "rpm": 60.0 / (2.0 * math.pi)}
#: Panels per figure when a diagram declares no plots (every column is drawn).
DEFAULT_PANELS_PER_FIGURE = 8
_ELEMENT = re.compile(r"^(.*)\[([0-9]+)\]$")


def require_matplotlib() -> None:
    """Raise a usage error with the install hint when matplotlib is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise DiagramError("plotting needs matplotlib, which is not installed", Location("<command line>"),
                           hint="pip install 'blockrun[plot]'") from None


# -- the data ------------------------------------------------------------------------------------


@dataclass
class Signals:
    """Recorded signals of one run (one batch instance): ``time`` (T,), columns (T,) or (T, n)."""

    time: np.ndarray
    columns: dict[str, np.ndarray]
    source: str = "<run>"
    label: str = ""   # how a legend names this run when it is compared with another
    units: dict[str, str] = field(default_factory=dict)  # column -> unit, from run.json

    def unit(self, name: str) -> str:
        """The recorded unit of a column, of a vector column ('q': its 'q[0]') or of one element."""
        m = _ELEMENT.match(name)
        for key in (name, f"{name}[0]") + ((m.group(1), f"{m.group(1)}[0]") if m else ()):
            if key in self.units:
                return self.units[key]
        return ""

    def unit_of(self, names: Sequence[str]) -> str:
        """The unit the columns `names` share ("" if unknown or different)."""
        found = {self.unit(n) for n in names}
        return found.pop() if len(found) == 1 else ""


    def get(self, name: str) -> tuple[np.ndarray, list[str]]:
        """Values (T, k) and line labels of a column, or of one element 'column[i]'."""
        if name in self.columns:
            v = self.columns[name]
            if v.ndim == 1:
                return v[:, None], [name]
            return v, [f"{name}[{i}]" for i in range(v.shape[1])]
        m = _ELEMENT.match(name)
        if m and m.group(1) in self.columns and self.columns[m.group(1)].ndim == 2:
            v, i = self.columns[m.group(1)], int(m.group(2))
            if i < v.shape[1]:
                return v[:, i:i + 1], [name]
        raise KeyError(name)


def from_recording(rec: Any, instance: int = 0) -> Signals:
    """The columns of a `Recording` (instance `instance` of a batch)."""
    cols = {}
    for name in rec.names:
        c = rec.column(name)[:, instance]
        cols[name] = c.reshape(len(c), -1) if c.ndim > 1 else c
    return Signals(rec.time, cols)


def read_signals(path: str | Path) -> Signals:
    """Read a run's ``signals.csv`` or ``signals.parquet`` (vector columns 'q[0]', 'q[1]', ... grouped)
    or ``signals.npz``."""
    path = Path(path)
    try:
        if path.suffix == ".npz":
            with np.load(path) as z:
                arrays = {k: z[k] for k in z.files}
            time = arrays.pop("time")
            cols = {k: (v[:, 0] if v.ndim == 2 else v[:, 0].reshape(len(v), -1)) for k, v in arrays.items()}
            return Signals(time, cols, str(path))
        if path.suffix == ".parquet":
            from .parquet import read_parquet
            header, data, _, _ = read_parquet(path)
        else:
            with open(path, encoding="utf-8") as f:
                header = f.readline().rstrip("\n").split(",")
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise DiagramError(f"cannot read {path}: {exc}", Location(str(path)),
                           hint="plot the folder of a run: blockrun plot out/<diagram name>") from None
    if not header or header[0] != "time":
        raise DiagramError(f"{path} is not a signals file (its first column is not 'time')", Location(str(path)))
    if data.size == 0:
        data = np.zeros((0, len(header)))
    cols: dict[str, np.ndarray] = {}
    i = 1
    while i < len(header):
        m = _ELEMENT.match(header[i])
        if m and m.group(2) == "0":
            base, j = m.group(1), i
            while j < len(header) and header[j] == f"{base}[{j - i}]":
                j += 1
            cols[base] = data[:, i:j]
            i = j
        else:
            cols[header[i]] = data[:, i]
            i += 1
    return Signals(data[:, 0], cols, str(path))


# -- the figures -----------------------------------------------------------------------------------


def default_plots(signals: Signals, name: str = "signals") -> dict[str, PlotSpec]:
    """Every recorded column against time, at most DEFAULT_PANELS_PER_FIGURE panels per figure."""
    names = list(signals.columns)
    plots: dict[str, PlotSpec] = {}
    per = DEFAULT_PANELS_PER_FIGURE
    for start in range(0, len(names), per):
        chunk = names[start:start + per]
        fname = name if start == 0 else f"{name}-{start // per + 1}"
        panels = [PanelSpec(signals=[c], commanded=[], label=c, unit=signals.unit(c), loc=Location())
                  for c in chunk]
        plots[fname] = PlotSpec(name=fname, kind="time", title="recorded signals", loc=Location(),
                                panels=panels)
    return plots


def axis_label(quantity: str, unit: str) -> str:
    return f"{quantity} [{unit}]" if unit else quantity


def _values(signals: Signals, name: str, loc: Location | None, unit: str) -> tuple[np.ndarray, list[str]]:
    try:
        v, labels = signals.get(name)
    except KeyError:
        raise DiagramError(f"plot signal '{name}' is not in {signals.source}", loc or Location(),
                           hint="the diagram changed since the run: run it again") from None
    return v * CONVERSIONS.get(unit, 1.0), labels


def _new_figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _pale(colour: str, amount: float = 0.55) -> tuple[float, float, float]:
    """`colour` mixed with white (amount 0: unchanged, 1: white): the other run of --compare."""
    from matplotlib.colors import to_rgb
    return tuple(c + (1.0 - c) * amount for c in to_rgb(colour))


# A 3-D trajectory keeps true proportions unless z's extent would be under this share of the
# largest horizontal one (a 1 m climb against 25 m of flight): then z is stretched, and the
# figure says by how much.
MIN_Z_SHARE = 0.25
#: A panel whose values span less than this share of their magnitude (or of 1 near zero) is
#: flat: round-off like 1e-16 is drawn as a flat line, not autoscaled into a wiggle.
FLAT_SPAN = 1e-9
#: A flat panel's half-height as a share of its level's magnitude (of 1 at zero), as matplotlib
#: draws a constant line.
FLAT_HALF_HEIGHT = 0.05


def _true_proportions(ax: Any, vals: list) -> float:
    """Box aspect of a 3-D axes from the data's extents (equal scales); returns the factor by
    which z had to be stretched (1.0: true proportions)."""
    ext = [float(np.ptp(v)) if len(v) else 0.0 for v in vals]
    span = max(ext[0], ext[1], ext[2], 1e-12)
    xy = [max(e, 1e-3 * span) for e in ext[:2]]
    z = max(ext[2], 1e-3 * span)
    stretch = max(1.0, MIN_Z_SHARE * max(xy) / z)
    ax.set_box_aspect((xy[0], xy[1], z * stretch))
    return stretch


def _floor_flat_span(ax: Any) -> None:
    """Give a panel whose lines are flat to round-off a readable span around their level."""
    ys = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]
    ys = [y[np.isfinite(y)] for y in ys]
    ys = [y for y in ys if y.size]
    if not ys:
        return
    lo, hi = min(float(y.min()) for y in ys), max(float(y.max()) for y in ys)
    level = 0.5 * (lo + hi)
    scale = max(abs(level), 1.0)
    if hi - lo >= FLAT_SPAN * scale:
        return
    if abs(level) < FLAT_SPAN:
        level = 0.0
    half = FLAT_HALF_HEIGHT * max(abs(level), 1.0)
    ax.set_ylim(level - half, level + half)


def time_figure(spec: PlotSpec, signals: Signals, title: str, reference: Signals | None = None) -> Any:
    """Stacked panels on a shared time axis; commanded[i] dashed in the colour of signals[i];
    a `reference` run's signals dotted in paler tints of the same colours (``blockrun plot --compare``)."""
    n = len(spec.panels)
    fig = _new_figure(8.0, 1.2 + 2.0 * n)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])
    t = signals.time
    for ax, panel in zip(axes, spec.panels):
        colour = 0
        for i, name in enumerate(panel.signals):
            loc = panel.signal_locs.get(name, panel.loc)
            v, labels = _values(signals, name, loc, panel.unit)
            ref = _values(reference, name, loc, panel.unit)[0] if reference is not None else None
            cmd = None
            if panel.commanded:
                cname = panel.commanded[i]
                cmd = _values(signals, cname, panel.signal_locs.get(cname, panel.loc), panel.unit)
            for j in range(v.shape[1]):
                ax.plot(t, v[:, j], color=f"C{colour % 10}", lw=1.2, label=labels[j])
                if cmd is not None and j < cmd[0].shape[1]:
                    ax.plot(t, cmd[0][:, j], "--", color=f"C{colour % 10}", lw=1.0, label=cmd[1][j])
                if ref is not None and j < ref.shape[1]:  # pale and dotted: unlike the dashed set point
                    ax.plot(reference.time, ref[:, j], ":", color=_pale(f"C{colour % 10}"), lw=1.8,
                            label=f"{labels[j]} ({reference.label})")
                colour += 1
        # a panel without a unit shows the recorded one (values are not converted then)
        ax.set_ylabel(axis_label(panel.label, panel.unit or signals.unit_of(panel.signals)))
        ax.grid(True, lw=0.4, alpha=0.6)
        _floor_flat_span(ax)
        if len(ax.get_lines()) > 1:
            ax.legend(loc="best", fontsize=8, ncol=min(4, len(ax.get_lines())))
    axes[-1].set_xlabel(axis_label("time", "s"))
    if len(t):
        axes[-1].set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    fig.suptitle(title)
    return fig


def xy_figure(spec: PlotSpec, signals: Signals, title: str, reference: Signals | None = None) -> Any:
    """A path: y against x (a top view), or a 3-D trajectory for kind 'xyz'; start and end marked;
    a `reference` run's path dotted."""
    three_d = spec.kind == "xyz"
    fig = _new_figure(7.0, 6.5)
    ax = fig.add_subplot(projection="3d") if three_d else fig.add_subplot()
    vals = [_values(signals, spec.axes[a], spec.signal_locs.get(spec.axes[a], spec.loc), spec.unit)[0][:, 0]
            for a in spec.kind]
    ax.plot(*vals, lw=1.2, color="C0", label="path")
    if reference is not None:
        ref = [_values(reference, spec.axes[a], spec.signal_locs.get(spec.axes[a], spec.loc), spec.unit)[0][:, 0]
               for a in spec.kind]
        ax.plot(*ref, ":", lw=1.4, color="C1", label=f"path ({reference.label})")
    if len(vals[0]):
        ax.plot(*[[v[0]] for v in vals], "o", color="C2", label=f"start (t = {signals.time[0]:g} s)")
        ax.plot(*[[v[-1]] for v in vals], "s", color="C3", label=f"end (t = {signals.time[-1]:g} s)")
    ax.set_xlabel(axis_label(spec.axes["x"], spec.unit))
    ax.set_ylabel(axis_label(spec.axes["y"], spec.unit))
    if three_d:
        ax.set_zlabel(axis_label(spec.axes["z"], spec.unit))
        stretch = _true_proportions(ax, vals)
        if stretch > 1.0 + 1e-9:
            fig.text(0.5, 0.02, f"z stretched {stretch:.3g}x (x and y to scale)", ha="center", fontsize=9)
    else:
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return fig


def figures(plots: dict[str, PlotSpec], signals: Signals, diagram_name: str = "",
            reference: Signals | None = None) -> dict[str, Any]:
    """One matplotlib Figure per plot entry, by name (with a `reference` run dotted, if given)."""
    require_matplotlib()
    out = {}
    for name, spec in plots.items():
        title = spec.title or name
        title = f"{diagram_name}: {title}" if diagram_name else title
        if reference is not None:
            title += f"\n(pale dotted: {reference.label})"
        draw = time_figure if spec.kind == "time" else xy_figure
        out[name] = _literal_unless_valid_math(draw(spec, signals, title, reference))
    return out


def _literal_unless_valid_math(fig: Any) -> Any:
    """Titles, labels and legends come from the user's file (and folder names): text with ``$``
    that matplotlib's mathtext cannot parse (``$\\undefined$``) would fail only when the figure
    is drawn, so such text is shown as typed (each ``$`` escaped) instead; valid math still renders."""
    from matplotlib.mathtext import MathTextParser
    from matplotlib.text import Text
    parser = MathTextParser("path")
    for text in fig.findobj(Text):
        s = text.get_text()
        if s.count("$") - s.count("\\$") < 2:
            continue  # no math: matplotlib shows it as it is
        try:
            parser.parse(s)
        except ValueError:
            text.set_text(s.replace("\\$", "$").replace("$", "\\$"))
    return fig


def save(figs: dict[str, Any], folder: str | Path, fmt: str = "png") -> list[Path]:
    """Write each figure as folder/<name>.<fmt> (each through a temporary file, so a failed write
    leaves no partial figure); return the paths. OutputError names the file that failed."""
    from .atomic import atomic_write
    if fmt not in FORMATS:
        raise DiagramError(f"unknown plot format {fmt!r}", Location("<command line>"),
                           hint="formats: " + ", ".join(FORMATS))
    folder = Path(folder)
    paths = []
    for name, fig in figs.items():
        path = path_inside(folder, f"{name}.{fmt}", "a figure")  # names are checked at load too
        atomic_write(path, lambda f, fig=fig: fig.savefig(f, format=fmt, dpi=110, metadata=_metadata(fmt)),
                     binary=True)
        paths.append(path)
    return paths


def _metadata(fmt: str) -> dict[str, Any]:
    """No creation dates in the files, so regenerating a figure changes it only if it differs."""
    if fmt == "png":
        return {"Software": None}
    if fmt == "svg":
        return {"Date": None}
    return {"CreationDate": None}


def plot_run(plots: dict[str, PlotSpec] | None, signals: Signals, folder: str | Path, fmt: str = "png",
             diagram_name: str = "", reference: Signals | None = None) -> list[Path]:
    """Draw a diagram's plots (or every column, when it declares none) and save them."""
    require_matplotlib()
    specs = plots if plots else default_plots(signals)
    figs = figures(specs, signals, diagram_name, reference)
    try:
        return save(figs, folder, fmt)
    finally:
        for fig in figs.values():
            fig.clear()


def read_run(folder: str | Path) -> tuple[dict, Signals]:
    """A run folder's run.json and its recorded signals."""
    folder = Path(folder)
    info_path = folder / "run.json"
    if not folder.is_dir():
        raise DiagramError(f"{folder}: no such folder", Location("<command line>"),
                           hint="give the output folder of a run, e.g. blockrun plot out/mass_spring")
    try:
        info = json.loads(info_path.read_text(encoding="utf-8"))
    except OSError:
        raise DiagramError(f"{info_path} not found", Location("<command line>"),
                           hint=f"run a diagram into this folder first: blockrun DIAGRAM.yaml --out {folder}") from None
    except ValueError as exc:
        raise DiagramError(f"{info_path} is not valid JSON ({exc})", Location(str(info_path))) from None
    if not isinstance(info, dict):
        raise DiagramError(f"{info_path} is not a run description", Location(str(info_path)))
    fmt = info.get("format", "csv")
    signals = read_signals(folder / f"signals.{fmt if fmt in ('npz', 'parquet') else 'csv'}")
    units = info.get("units")
    if isinstance(units, dict):
        signals.units = {str(k): str(v) for k, v in units.items()}
    return info, signals


def diagram_candidates(info: dict) -> Sequence[Path]:
    """Where the diagram of a run may be: its absolute path, then the path as given on the command line."""
    seen: list[Path] = []
    for key in ("diagram_path", "diagram"):
        value = info.get(key)
        if isinstance(value, str) and value and Path(value) not in seen:
            seen.append(Path(value))
    return seen
