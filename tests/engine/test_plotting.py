"""Plots: the `plots:` section (load-time checks), the figures (panels, lines, axis labels with
units, degrees), `--plot` and `blockrun plot OUTDIR`, and the missing-matplotlib hint.

Figures are checked through the matplotlib objects (axes, lines, labels, data), not pixels.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from blockrun.engine import DiagramError, Simulation, compile, load, load_text
from blockrun.engine.app.cli import main
from blockrun.engine.backends.fused import FusedSimulation
from blockrun.engine.output.plotting import (Signals, default_plots, figures, from_recording, plot_run,
                                      read_signals)

ROOT = Path(__file__).resolve().parents[2]
QUAD = ROOT / "diagrams" / "quad_fl.yaml"

# phi = sin(2 pi t) [rad], phi_d = 0.5 [rad], q = [2t, -t] (a vector column), over 1 s at dt = 0.01
WAVES = """\
blockrun: 1
name: waves
simulation: {t_end: 1.0, dt: 0.01, solver: rk4}
blocks:
  phi:   {type: Sine, amplitude: 1.0, frequency: 1.0}
  phi_d: {type: Constant, value: 0.5}
  clock: {type: Clock}
  q:     {type: Gain, gain: [2.0, -1.0], inputs: [clock]}
record:
  phi: phi
  phi_d: phi_d
  q: q
"""


def waves(plots: str = "") -> str:
    return WAVES + plots


def run_waves(plots: str):
    d = load_text(waves(plots), "waves.yaml")
    rec = Simulation(compile(d)).run()
    return d, from_recording(rec)


def load_error(text: str) -> DiagramError:
    with pytest.raises(DiagramError) as info:
        load_text(text, "waves.yaml")
    return info.value


def labels(ax) -> list[str]:
    return [line.get_label() for line in ax.get_lines()]


# -- the plots: section ---------------------------------------------------------------------------


def test_plots_section_is_stored_on_the_diagram():
    d = load_text(waves("""\
plots:
  angles:
    title: the angle
    panels:
      - {signals: [phi], commanded: [phi_d], label: angle, unit: deg}
      - {signals: "q[1]", unit: m}
  path: {kind: xy, x: "q[0]", y: "q[1]", unit: m}
"""), "waves.yaml")
    assert list(d.plots) == ["angles", "path"]
    a = d.plots["angles"]
    assert (a.kind, a.title, len(a.panels)) == ("time", "the angle", 2)
    assert (a.panels[0].signals, a.panels[0].commanded, a.panels[0].label, a.panels[0].unit) == \
        (["phi"], ["phi_d"], "angle", "deg")
    assert (a.panels[1].signals, a.panels[1].label) == (["q[1]"], "q[1]")   # default label: the names
    assert (d.plots["path"].kind, d.plots["path"].axes, d.plots["path"].unit) == \
        ("xy", {"x": "q[0]", "y": "q[1]"}, "m")


def test_a_diagram_without_plots_has_none():
    assert load_text(waves(), "waves.yaml").plots == {}


def test_unknown_signal_is_a_located_load_error_with_a_suggestion():
    text = waves("plots:\n  p:\n    panels:\n      - {signals: [phi, phi_dd], unit: rad}\n")
    err = load_error(text)
    assert "'phi_dd' is not a 'record' column" in err.message
    assert (err.loc.file, err.loc.line, err.loc.col) == ("waves.yaml", 16, 25)
    assert err.hint == "did you mean 'phi_d'?"


def test_unknown_axis_signal_of_an_xy_plot_is_located():
    err = load_error(waves("plots:\n  p: {kind: xyz, x: phi, y: phi_d, z: zz, unit: m}\n"))
    assert "plot 'p': 'z': 'zz' is not a 'record' column" in err.message
    assert err.loc.line == 14 and err.hint.startswith("record columns: phi, phi_d, q")


@pytest.mark.parametrize("plots, message", [
    ("plots: [a, b]\n", "'plots' must be a mapping"),
    ("plots:\n  p: {panels: [{signals: [phi]}]}\n", "plot 'p', panel 1 needs 'unit:'"),
    ("plots:\n  p: {panels: [{signals: [phi], unit: m, colour: red}]}\n", "unknown key 'colour'"),
    ("plots:\n  p: {panels: []}\n", "'panels' must be a non-empty list"),
    ("plots:\n  p: {title: x}\n", "plot 'p' has no 'panels'"),
    ("plots:\n  p: {panels: [{label: a, unit: m}]}\n", "plot 'p', panel 1 has no 'signals'"),
    ("plots:\n  p: {panels: [{signals: [phi, q], commanded: [phi_d], unit: m}]}\n",
     "'commanded' has 1 entries but 'signals' has 2"),
    ("plots:\n  p: {kind: polar, panels: []}\n", "unknown kind 'polar'"),
    ("plots:\n  p: {kind: xy, x: phi, unit: m}\n", "needs 'y:'"),
    ("plots:\n  p: {kind: xy, x: phi, y: phi, unit: m, panels: []}\n", "unknown key 'panels' in plot 'p' (kind xy)"),
    ("plots:\n  p: {kind: xy, x: phi, y: phi}\n", "plot 'p' needs 'unit:'"),
    ("plots:\n  p/q: {kind: xy, x: phi, y: phi, unit: m}\n", "plot name 'p/q'"),
    ("plots:\n  p: {panels: [{signals: [phi], unit: 3}]}\n", "'unit' must be a non-empty string"),
    ("plots:\n  p: {panels: [{signals: [3], unit: m}]}\n", "must be the name of a 'record' column"),
])
def test_structural_errors_in_plots(plots, message):
    err = load_error(waves(plots))
    assert message in err.message, err.message
    assert err.loc.line >= 13   # inside the plots: section


def test_plots_is_a_known_top_level_key_but_a_typo_is_not():
    err = load_error(waves("plot:\n  p: {kind: xy, x: phi, y: phi, unit: m}\n"))
    assert err.message == "unknown key 'plot' in the diagram" and err.hint == "did you mean 'plots'?"


# -- the figures ------------------------------------------------------------------------------------


def test_time_panels_share_the_time_axis_with_quantity_and_unit():
    d, sig = run_waves("""\
plots:
  angles:
    panels:
      - {signals: [phi], commanded: [phi_d], label: angle, unit: deg}
      - {signals: [q], label: ramp, unit: m}
""")
    fig = figures(d.plots, sig, d.name)["angles"]
    top, bottom = fig.axes
    assert top.get_shared_x_axes().joined(top, bottom)
    assert (top.get_ylabel(), bottom.get_ylabel(), bottom.get_xlabel()) == ("angle [deg]", "ramp [m]", "time [s]")
    assert fig.get_suptitle() == "waves: angles"
    assert labels(top) == ["phi", "phi_d"]
    assert labels(bottom) == ["q[0]", "q[1]"]          # a vector column: one line per element


def test_deg_converts_radians_and_commanded_is_dashed_in_the_signals_colour():
    d, sig = run_waves("plots:\n  a:\n    panels:\n      - {signals: [phi], commanded: [phi_d], unit: deg}\n")
    ax = figures(d.plots, sig)["a"].axes[0]
    actual, commanded = ax.get_lines()
    t = np.arange(101) * 0.01
    np.testing.assert_allclose(actual.get_xdata(), t, rtol=0, atol=1e-12)
    # RK4 evaluates the Sine exactly at each t: sin(2 pi t) rad in degrees
    np.testing.assert_allclose(actual.get_ydata(), np.sin(2 * math.pi * t) * 180 / math.pi, rtol=0, atol=1e-9)
    np.testing.assert_allclose(commanded.get_ydata(), np.full(101, 0.5 * 180 / math.pi), rtol=1e-15)
    assert (actual.get_linestyle(), commanded.get_linestyle()) == ("-", "--")
    assert actual.get_color() == commanded.get_color()


def test_rpm_converts_rad_per_s_and_other_units_are_labels_only():
    d, sig = run_waves("plots:\n  a:\n    panels:\n      - {signals: [phi_d], unit: rpm}\n"
                       "      - {signals: [phi_d], unit: rad/s}\n")
    rpm, rad = figures(d.plots, sig)["a"].axes
    assert rpm.get_lines()[0].get_ydata()[0] == pytest.approx(0.5 * 60 / (2 * math.pi), rel=1e-15)
    assert rad.get_lines()[0].get_ydata()[0] == 0.5


def test_one_element_of_a_vector_column():
    d, sig = run_waves("plots:\n  a:\n    panels:\n      - {signals: ['q[1]'], unit: m}\n")
    line = figures(d.plots, sig)["a"].axes[0].get_lines()[0]
    assert line.get_label() == "q[1]"
    assert line.get_ydata()[-1] == pytest.approx(-1.0, abs=1e-12)    # -t at t = 1


def test_an_element_beyond_the_vector_is_a_located_error_when_drawing():
    d, sig = run_waves("plots:\n  a:\n    panels:\n      - {signals: ['q[2]'], unit: m}\n")
    with pytest.raises(DiagramError) as info:
        figures(d.plots, sig)
    assert "plot signal 'q[2]' is not in" in info.value.message and info.value.loc.line == 16


def test_xy_and_xyz_figures():
    d, sig = run_waves("plots:\n  top: {kind: xy, x: 'q[0]', y: 'q[1]', unit: m}\n"
                       "  traj: {kind: xyz, x: 'q[0]', y: 'q[1]', z: phi, unit: m}\n")
    figs = figures(d.plots, sig)
    (ax,) = figs["top"].axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("q[0] [m]", "q[1] [m]")
    path = ax.get_lines()[0]
    np.testing.assert_allclose(path.get_xdata(), 2 * np.arange(101) * 0.01, atol=1e-12)
    np.testing.assert_allclose(path.get_ydata(), -np.arange(101) * 0.01, atol=1e-12)
    assert labels(ax) == ["path", "start (t = 0 s)", "end (t = 1 s)"]
    (ax3,) = figs["traj"].axes
    assert ax3.name == "3d"
    assert (ax3.get_xlabel(), ax3.get_ylabel(), ax3.get_zlabel()) == ("q[0] [m]", "q[1] [m]", "phi [m]")
    # x spans 2, y 1, z (a sine) 2: true proportions, no note
    box = ax3.get_box_aspect()
    np.testing.assert_allclose(box / box[0], [1.0, 0.5, 1.0], rtol=1e-3)
    assert [t.get_text() for t in figs["traj"].texts] == ["traj"]   # the title only


def test_a_flat_3d_trajectory_keeps_x_and_y_to_scale_and_says_z_is_stretched():
    d, sig = run_waves("plots:\n  traj: {kind: xyz, x: 'q[0]', y: 'q[1]', z: phi_d, unit: m}\n")
    sig.columns["phi_d"] = sig.columns["phi_d"] + 0.01 * sig.time[:, None]   # z: 0.01 against 2 in x
    fig = figures(d.plots, sig)["traj"]
    box = fig.axes[0].get_box_aspect()
    np.testing.assert_allclose(box / box[0], [1.0, 0.5, 0.25], rtol=1e-3)
    assert [t.get_text() for t in fig.texts] == ["z stretched 50x (x and y to scale)", "traj"]


def test_without_plots_every_column_is_drawn_eight_panels_per_figure():
    cols = {f"c{i}": np.arange(3.0) * i for i in range(10)}
    sig = Signals(np.arange(3.0), cols)
    specs = default_plots(sig)
    assert list(specs) == ["signals", "signals-2"]
    figs = figures(specs, sig)
    assert [len(f.axes) for f in figs.values()] == [8, 2]
    assert [ax.get_ylabel() for ax in figs["signals-2"].axes] == ["c8", "c9"]
    assert figs["signals-2"].axes[-1].get_xlabel() == "time [s]"


def test_quad_fl_declares_the_six_figures():
    d = load(QUAD)
    rec = FusedSimulation(compile(d, t_end=0.05)).run()
    figs = figures(d.plots, from_recording(rec), d.name)
    assert list(figs) == ["position", "attitude", "rotor_speeds", "voltages", "top_view", "trajectory"]
    pos = figs["position"].axes
    assert [ax.get_ylabel() for ax in pos] == ["altitude z [m]", "horizontal position [m]"]
    assert [labels(ax) for ax in pos] == [["z", "z_d"], ["x", "y"]]
    att = figs["attitude"].axes
    assert [labels(ax) for ax in att] == [["phi", "phi_d"], ["theta", "theta_d"], ["psi", "psi_d"]]
    assert all(ax.get_ylabel().endswith("[deg]") for ax in att)
    assert att[-1].get_xlabel() == "time [s]"
    assert labels(figs["rotor_speeds"].axes[0]) == ["omega1", "omega2", "omega3", "omega4"]
    assert figs["rotor_speeds"].axes[0].get_ylabel() == "rotor speed [rad/s]"
    # rotor 2 spins negative at hover: -sqrt(m g / 4k) = -248.41 rad/s
    assert figs["rotor_speeds"].axes[0].get_lines()[1].get_ydata()[0] == pytest.approx(-248.414, abs=1e-3)
    assert labels(figs["voltages"].axes[0]) == ["u1", "u2", "u3", "u4"]
    assert figs["voltages"].axes[0].get_ylabel() == "normalized voltage U [-]"
    assert (figs["top_view"].axes[0].get_xlabel(), figs["top_view"].axes[0].get_ylabel()) == ("x [m]", "y [m]")
    assert figs["trajectory"].axes[0].get_zlabel() == "z [m]"


# -- files and the command line -----------------------------------------------------------------------

PLOTTED = "plots:\n  angles:\n    panels:\n      - {signals: [phi], commanded: [phi_d], unit: deg}\n" \
          "  path: {kind: xy, x: 'q[0]', y: 'q[1]', unit: m}\n"


def write_waves(tmp_path: Path, plots: str = PLOTTED) -> Path:
    path = tmp_path / "waves.yaml"
    path.write_text(waves(plots))
    return path


def test_run_with_plot_writes_the_declared_figures(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([str(write_waves(tmp_path)), "--out", str(out), "--plot"]) == 0
    stdout = capsys.readouterr().out
    assert sorted(p.name for p in out.glob("*.png")) == ["angles.png", "path.png"]
    assert (out / "angles.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote 2 figures" in stdout


@pytest.mark.parametrize("fmt, magic", [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_plot_formats(tmp_path, capsys, fmt, magic):
    out = tmp_path / "out"
    assert main([str(write_waves(tmp_path)), "--out", str(out), "--plot", "--plot-format", fmt, "-q"]) == 0
    assert capsys.readouterr() == ("", "")
    assert (out / f"angles.{fmt}").read_bytes()[:len(magic)] == magic


def test_plot_outdir_from_csv_and_from_npz(tmp_path, capsys):
    diagram = write_waves(tmp_path)
    for fmt in ("csv", "npz"):
        out = tmp_path / fmt
        assert main([str(diagram), "--out", str(out), "--format", fmt, "-q"]) == 0
        assert not list(out.glob("*.png"))
        assert main(["plot", str(out)]) == 0
        assert sorted(p.name for p in out.glob("*.png")) == ["angles.png", "path.png"]
    assert "waves: wrote 2 figures" in capsys.readouterr().out


def test_read_signals_groups_vector_columns(tmp_path, capsys):
    out = tmp_path / "o"
    assert main([str(write_waves(tmp_path)), "--out", str(out), "-q"]) == 0
    sig = read_signals(out / "signals.csv")
    assert list(sig.columns) == ["phi", "phi_d", "q"]
    assert sig.columns["q"].shape == (101, 2)
    np.testing.assert_array_equal(sig.columns["q"][-1], [2.0, -1.0])
    assert sig.time[-1] == 1.0


def test_plot_outdir_with_another_folder_and_format(tmp_path, capsys):
    out = tmp_path / "o"
    assert main([str(write_waves(tmp_path)), "--out", str(out), "-q"]) == 0
    assert main(["plot", str(out), "--out", str(tmp_path / "figs"), "--format", "svg", "-q"]) == 0
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["angles.svg", "path.svg"]


def test_plot_outdir_notes_a_changed_diagram(tmp_path, capsys):
    diagram = write_waves(tmp_path)
    out = tmp_path / "o"
    assert main([str(diagram), "--out", str(out), "-q"]) == 0
    diagram.write_text(waves("plots:\n  only:\n    panels:\n      - {signals: [phi], unit: rad}\n"))
    assert main(["plot", str(out)]) == 0
    assert "changed since the run" in capsys.readouterr().err
    assert sorted(p.name for p in out.glob("*.png")) == ["only.png"]


def test_plot_outdir_without_its_diagram_draws_every_column(tmp_path, capsys):
    diagram = write_waves(tmp_path)
    out = tmp_path / "o"
    assert main([str(diagram), "--out", str(out), "-q"]) == 0
    diagram.unlink()
    assert main(["plot", str(out)]) == 0
    assert "was not found; plotting every recorded signal" in capsys.readouterr().err
    assert [p.name for p in out.glob("*.png")] == ["signals.png"]


def test_plot_outdir_takes_the_plots_of_another_diagram(tmp_path, capsys):
    out = tmp_path / "o"
    assert main([str(write_waves(tmp_path, "")), "--out", str(out), "-q"]) == 0
    other = tmp_path / "other.yaml"
    other.write_text(waves("plots:\n  mine:\n    panels:\n      - {signals: [phi_d], unit: rad}\n"))
    assert main(["plot", str(out), "--diagram", str(other), "-q"]) == 0
    assert [p.name for p in out.glob("*.png")] == ["mine.png"]


def test_plot_of_a_folder_without_a_run(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "run.json not found" in err and "hint: run a diagram into this folder first" in err
    assert main(["plot", str(tmp_path / "nope")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_a_failed_run_still_plots_what_it_recorded(tmp_path, capsys):
    path = tmp_path / "blow.yaml"
    path.write_text("blockrun: 1\nsimulation: {t_end: 1.0, dt: 0.01}\nblocks:\n"
                    "  c: {type: Constant, value: -1.0}\n  r: {type: Sqrt, inputs: [x]}\n"
                    "  x: {type: Integrator, initial: 0.5, inputs: [c]}\nrecord: [x, r]\n")
    out = tmp_path / "o"
    assert main([str(path), "--out", str(out), "--plot"]) == 1
    assert [p.name for p in out.glob("*.png")] == ["signals.png"]
    assert json.loads((out / "run.json").read_text())["status"] == "failed"


def test_missing_matplotlib_is_a_usage_error_with_the_install_hint(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)   # 'import matplotlib' now raises ImportError
    out = tmp_path / "o"
    assert main([str(write_waves(tmp_path)), "--out", str(out), "--plot"]) == 2
    err = capsys.readouterr().err
    assert err == ("<command line>: error: plotting needs matplotlib, which is not installed\n"
                   "  hint: pip install 'blockrun[plot]'\n")
    assert not out.exists()                                 # checked before the run
    with pytest.raises(DiagramError, match="needs matplotlib"):
        plot_run({}, Signals(np.zeros(1), {"a": np.zeros(1)}), tmp_path)


def test_the_engine_never_imports_matplotlib_on_import():
    code = ("import sys\nimport blockrun.engine, blockrun.engine.app.cli, blockrun.engine.output.plotting, "
            "blockrun.engine.output.graph, blockrun.engine.output.progress, blockrun.engine.app.docgen\n"
            "from blockrun.engine import compile, load\n"
            "compile(load(sys.argv[1]))\n"
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'\n")
    r = subprocess.run([sys.executable, "-c", code, str(QUAD)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_compare_draws_the_other_run_dotted_in_the_same_colours(tmp_path):
    """`blockrun plot A --compare B`: B's signals dotted beside A's, in the panels of the diagram."""
    d, sig = run_waves(PLOTTED)
    ref = Signals(sig.time, {k: 2 * v for k, v in sig.columns.items()}, label="before")
    figs = figures(d.plots, sig, d.name, reference=ref)
    ax = figs["angles"].axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert lines["phi (before)"].get_linestyle() == ":"
    # the same hue, paler: told apart from the set point, which is dashed in the signal's colour
    own, other = (np.array(to_rgb(lines[k].get_color())) for k in ("phi", "phi (before)"))
    np.testing.assert_allclose(other, own + 0.55 * (1 - own), atol=1e-12)
    set_points = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert set_points and all(to_rgb(ln.get_color()) != tuple(other) for ln in set_points)
    np.testing.assert_allclose(lines["phi (before)"].get_ydata(), 2 * lines["phi"].get_ydata())
    assert "(pale dotted: before)" in figs["angles"].get_suptitle()
    path_labels = [line.get_label() for line in figs["path"].axes[0].get_lines()]
    assert "path (before)" in path_labels


def test_plot_compare_from_the_command_line(tmp_path, capsys):
    diagram = write_waves(tmp_path)
    assert main([str(diagram), "--out", str(tmp_path / "a"), "-q"]) == 0
    assert main([str(diagram), "--out", str(tmp_path / "b"), "-q"]) == 0
    assert main(["plot", str(tmp_path / "b"), "--compare", str(tmp_path / "a"), "--out", str(tmp_path / "c"),
                 "-q"]) == 0
    assert sorted(p.name for p in (tmp_path / "c").glob("*.png")) == ["angles.png", "path.png"]
    assert main(["plot", str(tmp_path / "b"), "--compare", str(tmp_path / "missing")]) == 2


def test_axes_without_a_declared_unit_show_the_recorded_one(tmp_path):
    """A run without a plots: section draws every column with its unit from run.json."""
    d = tmp_path / "u.yaml"
    d.write_text("blockrun: 1\nsimulation: {t_end: 0.1, dt: 0.01}\nblocks:\n"
                 "  quad: {type: QuadcopterDynamics, inputs: [w]}\n  w: {type: Constant, value: [1, -1, 1, -1]}\n"
                 "  g: {type: Gain, gain: 2, inputs: [quad.position]}\n"
                 "record: {p: quad.position, rates: quad.rates, twice: g, stated: {signal: g, unit: m}}\n")
    out = tmp_path / "o"
    assert main([str(d), "--out", str(out), "-q"]) == 0
    from blockrun.engine.output.plotting import read_run
    _, sig = read_run(out)
    figs = figures(default_plots(sig), sig)
    ylabels = [ax.get_ylabel() for fig in figs.values() for ax in fig.axes]
    assert ylabels == ["p [m]", "rates [rad/s]", "twice", "stated [m]"]


def test_sweeps_are_plotted_instance_by_instance(tmp_path, capsys, monkeypatch):
    """--plot on a sweep run one by one, and 'blockrun plot --each' of a sweep's folder (also a
    batch): each instance's figures in its own folder, titled with its swept values."""
    from blockrun.engine.app import runner
    diagram = write_waves(tmp_path)
    out = tmp_path / "sw"
    assert main([str(diagram), "--sweep", "phi_d.value=0.1,0.2", "--out", str(out), "--plot"]) == 0
    for i in ("000", "001"):
        assert sorted(p.name for p in (out / "instances" / i).glob("*.png")) == ["angles.png", "path.png"]
    assert "waves (phi_d.value=0.2): wrote 2 figures" in capsys.readouterr().out
    # more than ONE_BY_ONE_MAX instances run as a batch: lowered to 2, three instances are
    # a batch (instead of 25 instances and 50 figures at the shipped limit of 20)
    monkeypatch.setattr(runner, "ONE_BY_ONE_MAX", 2)
    batch = tmp_path / "batch"
    assert main([str(diagram), "--sweep", "phi_d.value=0.0,0.01,0.02", "--out", str(batch), "-q"]) == 0
    assert json.loads((batch / "run.json").read_text())["mode"] == "batch"
    assert main(["plot", str(batch), "--out", str(tmp_path / "figs"), "-q", "--each"]) == 0
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["000", "001", "002"]
    for i in ("000", "002"):
        assert sorted(p.name for p in (tmp_path / "figs" / i).glob("*.png")) == ["angles.png", "path.png"]


def test_labels_that_are_not_valid_mathtext_are_drawn_as_typed(tmp_path, capsys):
    r"""'$\undefinedcommand$' passed validate and crashed matplotlib at --plot; now it is shown
    literally, while valid math in another label still renders as math."""
    plots = ("plots:\n  a:\n    title: 'gain $\\undefinedcommand$'\n    panels:\n"
             "      - {signals: [phi], label: 'angle $\\phi$', unit: deg}\n"
             "      - {signals: [phi_d], label: 'bad $\\frac{1}$', unit: '-'}\n")
    diagram = tmp_path / "waves.yaml"
    diagram.write_text(waves(plots))
    assert main(["run", str(diagram), "--out", str(tmp_path / "o"), "--plot", "--quiet"]) == 0, \
        capsys.readouterr().err
    assert (tmp_path / "o" / "a.png").stat().st_size > 0
    d, sig = run_waves(plots)
    fig = figures(d.plots, sig, d.name)["a"]
    assert fig.get_suptitle() == "waves: gain \\$\\undefinedcommand\\$"
    top, bottom = fig.axes
    assert top.get_ylabel() == "angle $\\phi$ [deg]"          # valid math: unchanged
    assert bottom.get_ylabel() == "bad \\$\\frac{1}\\$ [-]"


def test_a_sweep_folder_is_plotted_with_every_instance_in_the_same_panels(tmp_path, capsys):
    """#14 item 5: few instances as lines coloured by the swept value (with a colour bar), many as
    the mean and the 5-95 % band; a histogram per metric."""
    from blockrun.engine.format.diagram import load
    from blockrun.engine.output.ensemble import OVERLAY_MAX, ensemble_time_figure
    from blockrun.engine.output.plotting import read_run
    metrics = "metrics:\n  peak: max(phi)\n  late: final(phi)\n"
    diagram = tmp_path / "waves.yaml"
    diagram.write_text(waves(PLOTTED) + metrics)
    few, many = tmp_path / "few", tmp_path / "many"
    assert main([str(diagram), "--sweep", "phi_d.value=0.1,0.2,0.3", "--out", str(few), "-q"]) == 0
    values = ",".join(str(0.01 * i) for i in range(OVERLAY_MAX + 5))
    assert main([str(diagram), "--sweep", f"phi_d.value={values}", "--out", str(many), "-q"]) == 0
    assert main(["plot", str(few)]) == 0
    assert "wrote 3 figures of 3 instances" in capsys.readouterr().out
    assert sorted(p.name for p in few.glob("*.png")) == ["angles.png", "metrics.png", "path.png"]
    assert main(["plot", str(many), "-q"]) == 0
    assert sorted(p.name for p in many.glob("*.png")) == ["angles.png", "metrics.png", "path.png"]

    spec = load(str(diagram)).plots["angles"]
    runs = [read_run(few / "instances" / f"00{i}")[1] for i in range(3)]
    fig = ensemble_time_figure(spec, runs, "t", ["red", "green", "blue"])
    phi_lines = [ln for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "-"]
    assert [ln.get_color() for ln in phi_lines][:3] == ["red", "green", "blue"]
    np.testing.assert_allclose(phi_lines[1].get_ydata(), runs[1].columns["phi"] * 180 / np.pi, rtol=1e-15)
    crowd = [read_run(many / "instances" / f"{i:03d}")[1] for i in range(OVERLAY_MAX + 5)]
    fig = ensemble_time_figure(spec, crowd, "t", None)
    assert len(fig.axes[0].collections) >= 1, "the 5-95 % band"
    mean = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "phi mean"][0]
    stacked = np.stack([r.columns["phi"] for r in crowd]) * 180 / np.pi
    np.testing.assert_allclose(mean.get_ydata(), stacked.mean(axis=0), rtol=1e-12)


def test_color_by_names_a_summary_column(tmp_path, capsys):
    diagram = write_waves(tmp_path)
    out = tmp_path / "sw"
    assert main([str(diagram), "--sweep", "phi_d.value=0.1,0.2", "--out", str(out), "-q"]) == 0
    assert main(["plot", str(out), "--color-by", "nosuch"]) == 2
    assert "--color-by nosuch: summary.csv has no column 'nosuch'" in capsys.readouterr().err


@pytest.mark.parametrize("level, noise, expected", [
    (0.0, 1e-16, (-0.05, 0.05)),        # an altitude held at zero: round-off is not a wiggle
    (2.0, 4e-16, (1.9, 2.1)),           # a held level: 5 % either side, as for a constant line
    (0.0, 0.0, (-0.05, 0.05)),
])
def test_a_panel_flat_to_round_off_is_drawn_flat(level, noise, expected):
    t = np.arange(100) * 0.01
    z = level + noise * np.sin(37.0 * t)
    sig = Signals(t, {"z": z[:, None]}, units={"z": "m"})
    fig = figures(default_plots(sig), sig)["signals"]
    assert fig.axes[0].get_ylim() == pytest.approx(expected)


def test_a_panel_that_moves_keeps_matplotlib_autoscaling():
    t = np.arange(100) * 0.01
    sig = Signals(t, {"z": (1e-6 * t)[:, None]}, units={"z": "m"})     # small but real: 1 um over 1 s
    lo, hi = figures(default_plots(sig), sig)["signals"].axes[0].get_ylim()
    assert hi - lo < 2e-6 and lo <= 0.0 and hi >= 0.99e-6
