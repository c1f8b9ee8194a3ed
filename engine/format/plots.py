"""The ``plots:`` section of a diagram: which figures a run draws from its recorded columns.

    plots:
      altitude:                      # a figure, drawn to altitude.png
        title: Altitude hold
        panels:                      # kind 'time' (the default): panels on a shared time axis
          - {signals: [z, z_d], label: altitude, unit: m}
      track: {kind: xy, x: x, y: y, unit: m}      # kind 'xy' (or 'xyz'): one column against another

`parse_plots` checks the section against the diagram's ``record`` columns (a column, or
``column[i]`` for one element of a vector column) and gives one `PlotSpec` per figure; the
drawing is `blockrun.engine.output.plotting`'s.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from ..base import limits, names
from ..base.errors import DiagramError, Location
from .checks import check_keys, expect_mapping, kind_of, near
from .yamlio import LocDict, LocList

PLOT_KINDS = ("time", "xy", "xyz")
PLOT_KEYS = {"time": ("kind", "title", "panels"), "xy": ("kind", "title", "x", "y", "unit"),
             "xyz": ("kind", "title", "x", "y", "z", "unit")}
PANEL_KEYS = ("signals", "commanded", "label", "unit")
WHY_FIGURE = "the name is the figure's file name (position -> position.png)"
_ELEMENT = re.compile(r"^(.*)\[([0-9]+)\]$")


@dataclass
class PanelSpec:
    """One panel of a time plot: record columns drawn against time on one axis.

    ``commanded[i]``, if given, is the set point of ``signals[i]`` (drawn dashed in its colour)."""

    signals: list[str]
    commanded: list[str]
    label: str
    unit: str
    loc: Location
    signal_locs: dict[str, Location] = field(default_factory=dict)


@dataclass
class PlotSpec:
    """One entry of a diagram's ``plots`` section: one figure (``time``, ``xy`` or ``xyz``)."""

    name: str
    kind: str
    title: str
    loc: Location
    panels: list[PanelSpec] = field(default_factory=list)     # kind 'time'
    axes: dict[str, str] = field(default_factory=dict)        # kind 'xy'/'xyz': 'x', 'y', 'z' -> column
    unit: str = ""                                            # kind 'xy'/'xyz'
    signal_locs: dict[str, Location] = field(default_factory=dict)


def _plot_signal(value: Any, loc: Location, columns: list[str], what: str) -> str:
    """A record column name, or 'column[i]' for one element of a vector column."""
    if not isinstance(value, str) or not value.strip():
        raise DiagramError(f"{what} must be the name of a 'record' column, not {kind_of(value)}", loc)
    name = value.strip()
    m = _ELEMENT.match(name)
    base = m.group(1) if m and name not in columns else name
    if base not in columns:
        close = near(base, columns)
        raise DiagramError(f"{what}: '{name}' is not a 'record' column", loc,
                           hint=close or ("record columns: " + ", ".join(columns) if columns else
                                         "plots draw recorded signals: add it to 'record'"))
    return name


def parse_plots(raw: Any, loc: Location, columns: list[str]) -> dict[str, PlotSpec]:
    """The checked ``plots:`` section `raw` (at `loc`), given the diagram's record `columns`."""
    raw = expect_mapping(raw, loc, "'plots'", hint="write one 'figure_name: {panels: [...]}' entry per figure")
    plots: dict[str, PlotSpec] = {}
    n_panels = 0
    for fname, fdata in raw.items():
        floc = raw.key_loc(fname)
        names.check(names.FILE_NAME, fname, floc, "plot name", WHY_FIGURE, fallback="figure")
        fdata = expect_mapping(fdata, raw.loc_of(fname), f"plot '{fname}'",
                               hint="write {panels: [{signals: [...], label: ..., unit: ...}]}")
        kind = fdata.get("kind", "time")
        if kind not in PLOT_KINDS:
            raise DiagramError(f"plot '{fname}': unknown kind {kind!r}", fdata.loc_of("kind"),
                               hint=near(kind, PLOT_KINDS) or "kinds: " + ", ".join(PLOT_KINDS))
        check_keys(fdata, PLOT_KEYS[kind], f"plot '{fname}' (kind {kind})")
        title = fdata.get("title", "")
        if not isinstance(title, str):
            raise DiagramError(f"plot '{fname}': 'title' must be a string", fdata.loc_of("title"))
        _check_text_length(title, fdata.loc_of("title"), f"plot '{fname}': 'title'")
        spec = PlotSpec(name=fname, kind=kind, title=title.strip(), loc=floc)
        if kind == "time":
            if "panels" not in fdata:
                raise DiagramError(f"plot '{fname}' has no 'panels'", fdata.loc,
                                   hint="add 'panels: [{signals: [z, z_d], label: altitude, unit: m}]'")
            panels = fdata["panels"]
            if not isinstance(panels, LocList) or not panels:
                raise DiagramError(f"plot '{fname}': 'panels' must be a non-empty list", fdata.loc_of("panels"),
                                   hint="one entry per panel, stacked on a shared time axis")
            for i, pdata in enumerate(panels):
                n_panels = _count_panel(n_panels, panels.loc_of(i))
                spec.panels.append(_panel(pdata, panels.loc_of(i), columns, f"plot '{fname}', panel {i + 1}"))
        else:
            n_panels = _count_panel(n_panels, floc)
            for axis in kind:
                if axis not in fdata:
                    raise DiagramError(f"plot '{fname}' (kind {kind}) needs '{axis}:' (a record column)",
                                       fdata.loc, hint=f"for example {axis}: {axis}")
                spec.axes[axis] = _plot_signal(fdata[axis], fdata.loc_of(axis), columns,
                                               f"plot '{fname}': '{axis}'")
                spec.signal_locs[spec.axes[axis]] = fdata.loc_of(axis)
            spec.unit = _unit(fdata, f"plot '{fname}'")
        plots[fname] = spec
    return plots


def _count_panel(n: int, loc: Location) -> int:
    """One more panel; past the 'plot_panels' limit, a located error at it."""
    if n + 1 > limits.get("plot_panels"):
        raise DiagramError(f"'plots' has more than {limits.get('plot_panels'):,} panels", loc,
                           hint="split the figures across runs, or " + limits.how_to_raise("plot_panels"))
    return n + 1


def _check_text_length(text: str, loc: Location, what: str) -> None:
    if len(text) > limits.get("text_length"):
        raise DiagramError(f"{what} is longer than {limits.get('text_length'):,} characters", loc,
                           hint="shorten it (it is drawn on one line); " + limits.how_to_raise("text_length"))


def _unit(d: LocDict, what: str) -> str:
    if "unit" not in d:
        raise DiagramError(f"{what} needs 'unit:' (shown on the axis)", d.loc,
                           hint="for example unit: m, or unit: deg (radians converted), or unit: '-'")
    unit = d["unit"]
    if not isinstance(unit, str) or not unit.strip():
        raise DiagramError(f"{what}: 'unit' must be a non-empty string", d.loc_of("unit"),
                           hint="quote units YAML would read otherwise, e.g. unit: '-'")
    return unit.strip()


def _panel(pdata: Any, loc: Location, columns: list[str], what: str) -> PanelSpec:
    pdata = expect_mapping(pdata, loc, what, hint="write {signals: [z, z_d], label: altitude, unit: m}")
    check_keys(pdata, PANEL_KEYS, what)
    names: dict[str, list[str]] = {}
    locs: dict[str, Location] = {}
    for key in ("signals", "commanded"):
        value = pdata.get(key, None)
        if value is None:
            names[key] = []
            continue
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list) or not items:
            raise DiagramError(f"{what}: '{key}' must be a record column or a non-empty list of them",
                               pdata.loc_of(key))
        out = []
        for j, item in enumerate(items):
            iloc = items.loc_of(j) if isinstance(items, LocList) else pdata.loc_of(key)
            out.append(_plot_signal(item, iloc, columns, f"{what}: '{key}'"))
            locs.setdefault(out[-1], iloc)
        names[key] = out
    if not names["signals"]:
        raise DiagramError(f"{what} has no 'signals'", pdata.loc, hint="add 'signals: [<record column>, ...]'")
    if names["commanded"] and len(names["commanded"]) != len(names["signals"]):
        raise DiagramError(f"{what}: 'commanded' has {len(names['commanded'])} entries but 'signals' has "
                           f"{len(names['signals'])}", pdata.loc_of("commanded"),
                           hint="commanded[i] is the set point of signals[i]: give one per signal")
    label = pdata.get("label", ", ".join(names["signals"]))
    if not isinstance(label, str) or not label.strip():
        raise DiagramError(f"{what}: 'label' must be a non-empty string", pdata.loc_of("label"))
    _check_text_length(label, pdata.loc_of("label") if "label" in pdata else loc, f"{what}: 'label'")
    return PanelSpec(signals=names["signals"], commanded=names["commanded"], label=label.strip(),
                     unit=_unit(pdata, what), loc=loc, signal_locs=locs)
