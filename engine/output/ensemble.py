"""Figures of many runs: a sweep's or Monte Carlo batch's instances in the same panels.

`blockrun plot OUT` on a sweep folder draws the diagram's `plots:` figures with every instance
(from its instances/NNN/ folders or its traces/ Parquet dataset) in the same panels: up to `OVERLAY_MAX` instances as lines coloured by a swept value (the first
swept column, or `--color-by NAME`, with a colour bar), more as the mean and the 5-95 %
band at each recorded time. A histogram per metric (the `metrics:` section, from
summary.csv) goes into `metrics.<fmt>`. Instances that recorded nothing are left out and
counted in the title.
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..format.plots import PlotSpec
from ..base.errors import DiagramError, Location
from .plotting import (_literal_unless_valid_math, _new_figure, _values, axis_label, default_plots, read_run,
                       require_matplotlib, save)

#: at most this many instances are drawn as lines; more as mean and 5-95 % band
OVERLAY_MAX = 20
BAND = (5.0, 95.0)


def read_trace_members(folder: Path, n: int | None, units: dict[str, str]) -> list[tuple[int, Any]]:
    """(instance, `Signals`) of each part of a sweep folder's traces/ dataset (traceset.py), in
    instance order: those below `n` (its run.json's batch) when given; [] without a dataset."""
    from .plotting import read_signals
    from .traceset import TRACES, parts
    if not (folder / TRACES).is_dir():
        return []
    members = []
    for i, path in parts(folder / TRACES):
        if n is None or i < n:
            signals = read_signals(path)
            signals.units = dict(units)
            members.append((i, signals))
    return members


def read_summary(folder: Path) -> list[dict[str, str]]:
    """summary.csv's rows ([] when there is none)."""
    try:
        with open(folder / "summary.csv", newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))
    except OSError:
        return []


def colour_values(rows: list[dict[str, str]], swept: Sequence[str], by: str | None) -> tuple[str, np.ndarray] | None:
    """(name, one float per instance) to colour lines by: `by`, else the first numeric swept column."""
    if by is not None and rows and by not in rows[0]:
        raise DiagramError(f"--color-by {by}: summary.csv has no column '{by}'", Location("<command line>"),
                           hint="columns: " + ", ".join(rows[0]))
    for name in ([by] if by else list(swept)):
        try:
            return name, np.array([float(r[name]) for r in rows])
        except (KeyError, ValueError):
            if by:
                raise DiagramError(f"--color-by {by}: its values are not all numbers", Location("<command line>"))
    return None


def _stacked(runs: list[Any], name: str, loc: Any, unit: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Times (T,) and values (R, T, k) of a signal over runs, shorter runs padded with NaN."""
    longest = max(runs, key=lambda s: len(s.time))
    t = longest.time
    first, labels = _values(runs[0], name, loc, unit)
    out = np.full((len(runs), len(t), first.shape[1]), np.nan)
    for i, s in enumerate(runs):
        v = _values(s, name, loc, unit)[0]
        out[i, :len(v)] = v
    return t, out, labels


def _draw_lines(ax: Any, t: np.ndarray, v: np.ndarray, colours: list[Any], label: str) -> None:
    for i in range(v.shape[0]):
        ax.plot(t, v[i], color=colours[i], lw=0.9, alpha=0.85, label=label if i == 0 else None)


def _draw_band(ax: Any, t: np.ndarray, v: np.ndarray, colour: str, label: str) -> None:
    with np.errstate(all="ignore"):
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN times (every run ended before)
            lo, hi = np.nanpercentile(v, BAND, axis=0)
            mean = np.nanmean(v, axis=0)
    ax.fill_between(t, lo, hi, color=colour, alpha=0.25, lw=0, label=f"{label} {BAND[0]:g}-{BAND[1]:g} %")
    ax.plot(t, mean, color=colour, lw=1.4, label=f"{label} mean")


def ensemble_time_figure(spec: PlotSpec, runs: list[Any], title: str, colours: list[Any] | None) -> Any:
    """Stacked panels on a shared time axis with every run; set points dashed black (of the first run)."""
    n = len(spec.panels)
    fig = _new_figure(8.0, 1.2 + 2.0 * n)
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])
    overlay = len(runs) <= OVERLAY_MAX
    t = max(runs, key=lambda s: len(s.time)).time
    for ax, panel in zip(axes, spec.panels):
        k = 0
        for i, name in enumerate(panel.signals):
            loc = panel.signal_locs.get(name, panel.loc)
            t, v, labels = _stacked(runs, name, loc, panel.unit)
            for j in range(v.shape[2]):
                base = f"C{k % 10}"
                if overlay:
                    _draw_lines(ax, t, v[:, :, j], colours or [base] * len(runs), labels[j])
                else:
                    _draw_band(ax, t, v[:, :, j], base, labels[j])
                k += 1
            if panel.commanded:
                cname = panel.commanded[i]
                cv, clabels = _values(runs[0], cname, panel.signal_locs.get(cname, panel.loc), panel.unit)
                for j in range(cv.shape[1]):
                    ax.plot(runs[0].time, cv[:, j], "--", color="black", lw=1.0, label=clabels[j])
        ax.set_ylabel(axis_label(panel.label, panel.unit or runs[0].unit_of(panel.signals)))
        ax.grid(True, lw=0.4, alpha=0.6)
        handles = [h for h in ax.get_legend_handles_labels()[1] if h]
        if len(handles) > 1:
            ax.legend(loc="best", fontsize=8, ncol=min(4, len(handles)))
    axes[-1].set_xlabel(axis_label("time", "s"))
    if len(t):
        axes[-1].set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    fig.suptitle(title)
    return fig


def ensemble_xy_figure(spec: PlotSpec, runs: list[Any], title: str, colours: list[Any] | None) -> Any:
    """Every run's path (y against x; kind 'xyz' drawn as its top view with z in the title's note)."""
    fig = _new_figure(7.0, 6.5)
    ax = fig.add_subplot()
    many = len(runs) > OVERLAY_MAX
    for i, s in enumerate(runs):
        x = _values(s, spec.axes["x"], spec.signal_locs.get(spec.axes["x"], spec.loc), spec.unit)[0][:, 0]
        y = _values(s, spec.axes["y"], spec.signal_locs.get(spec.axes["y"], spec.loc), spec.unit)[0][:, 0]
        colour = colours[i] if colours and not many else "C0"
        ax.plot(x, y, color=colour, lw=0.6 if many else 1.0, alpha=0.3 if many else 0.9)
    ax.set_xlabel(axis_label(spec.axes["x"], spec.unit))
    ax.set_ylabel(axis_label(spec.axes["y"], spec.unit))
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.4, alpha=0.6)
    fig.suptitle(title + ("\n(top view of the 3-D paths)" if spec.kind == "xyz" else ""))
    return fig


def metric_histograms(rows: list[dict[str, str]], metrics: Sequence[str], title: str) -> Any | None:
    """One histogram panel per metric (the instances that computed it)."""
    if not metrics or not rows:
        return None
    fig = _new_figure(8.0, 1.2 + 2.2 * len(metrics))
    axes = np.atleast_1d(fig.subplots(len(metrics), 1, squeeze=False)[:, 0])
    for ax, name in zip(axes, metrics):
        values = np.array([float(r[name]) for r in rows if r.get(name) not in (None, "")])
        finite = values[np.isfinite(values)]
        bins = int(np.clip(np.sqrt(len(finite)), 5, 50)) if len(finite) else 5
        ax.hist(finite, bins=bins, color="C0", alpha=0.8)
        note = f", {len(values) - len(finite)} not a number" if len(finite) < len(values) else ""
        ax.set_xlabel(name)
        ax.set_ylabel("instances")
        ax.set_title(f"{name}: mean {finite.mean():.4g}, std {finite.std():.3g} ({len(finite)} runs{note})"
                     if len(finite) else f"{name}: no finite values", fontsize=9)
        ax.grid(True, lw=0.4, alpha=0.6)
    fig.suptitle(title)
    return fig


def plot_ensemble(folder: Path, members: list[tuple[int, Any]], plots: dict[str, PlotSpec] | None, out: Path,
                  fmt: str, name: str, color_by: str | None) -> list[Path]:
    """Draw and save the ensemble figures of a sweep folder; return the paths written. `members`
    are (instance, its `Signals`) of the instances whose traces were kept, from instances/NNN/ or
    the traces/ dataset (`read_members`); none: a Monte Carlo run without traces."""
    require_matplotlib()
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    runs = [signals for _, signals in members if len(signals.time)]
    kept = [i for i, signals in members if len(signals.time)]
    skipped = len(members) - len(runs)
    rows = read_summary(folder)
    header = list(rows[0]) if rows else []
    status_at = header.index("status") if "status" in header else len(header)
    swept = header[1:status_at]
    metrics = [c for c in header[status_at + 1:] if not c.startswith("final ")]  # written between them
    if not runs:
        if not members and metrics:  # a Monte Carlo run without its traces: the metrics alone
            hist = metric_histograms(rows, metrics, f"{name}: metrics ({len(rows)} instances)")
            try:
                return save({"metrics": hist}, out, fmt)
            finally:
                hist.clear()
        raise DiagramError(f"{folder}: no instance recorded any samples, so there is nothing to plot",
                           Location("<command line>"),
                           hint="check the diagram's 'record' section" if members else
                           "run it with --keep-traces to plot the signals, or give the diagram 'metrics:'")
    by = colour_values(rows, swept, color_by) if len(runs) <= OVERLAY_MAX and max(kept) < len(rows) else None
    colours = None
    if by is not None:
        values = by[1][kept]
        norm = Normalize(values.min(), values.max() if values.max() > values.min() else values.min() + 1.0)
        cmap = colormaps["viridis"]
        colours = [cmap(norm(v)) for v in values]
    how = f"{len(runs)} runs" + (f" ({skipped} recorded nothing)" if skipped else "")
    how += "" if len(runs) <= OVERLAY_MAX else f": mean and {BAND[0]:g}-{BAND[1]:g} % band"
    figs = {}
    for fname, spec in (plots or default_plots(runs[0])).items():
        title = f"{name}: {spec.title or fname} ({how})"
        draw = ensemble_time_figure if spec.kind == "time" else ensemble_xy_figure
        fig = draw(spec, runs, title, colours)
        if by is not None:
            fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=fig.axes, label=by[0], shrink=0.8)
        figs[fname] = _literal_unless_valid_math(fig)
    hist = metric_histograms(rows, metrics, f"{name}: metrics ({len(rows)} instances)")
    if hist is not None:
        figs["metrics" if "metrics" not in figs else "metrics_histograms"] = hist
    try:
        return save(figs, out, fmt)
    finally:
        for fig in figs.values():
            fig.clear()
