"""The fused backend (generated straight-line code) against the reference interpreter."""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import Simulation, SimulationFault, compile, load
from blockrun.engine.app.cli import main
from blockrun.engine.plan.codegen import generate
from blockrun.engine.backends.fused import FusedSimulation

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"
SHIPPED = sorted(DIAGRAMS.glob("*.yaml"))


# The quadcopters' Figure 4 script takes 25 s (25,000 interpreter steps, ~50 s of CPU each). The
# same diagram flies every phase of it in 1.5 s: climb, yaw, tilt on both axes (phi_d up to
# its tilt_max limit), release into position hold. Their full 25 s flight is checked on the
# fused backend by tests/diagrams/test_quad_fl.py (Figure 4, and compact == flagship).
QUICK_FLIGHT = {"joystick.script": [[0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 1.0, 0.0, 0.0], [0.4, -1.0, 0.0, 0.0, 0.0],
                                    [0.7, 0.0, 0.0, 0.6, 1.0], [1.1, 0.0, 0.0, 0.0, 0.0]]}
QUICK_T_END = 1.5
QUADCOPTERS = ("quad_fl.yaml", "quad_fl_compact.yaml", "quad_fl_sensors.yaml")


def _shipped_plan(path: Path):
    """The shipped diagram as it is; a quadcopter with QUICK_FLIGHT's script."""
    if path.name in QUADCOPTERS:
        return compile(load(path), params=QUICK_FLIGHT, t_end=QUICK_T_END)
    return compile(load(path))


@functools.cache
def _interpreted(name: str):
    """(plan, the interpreter's recording) of a shipped diagram, run once for the module (a
    plan is immutable and shared; the recordings are only read)."""
    plan = _shipped_plan(DIAGRAMS / name)
    return plan, Simulation(plan).run()


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_diagram_gives_the_same_traces_both_ways(path):
    """Every shipped diagram, every recorded column, fused against the interpreter: whole runs,
    except the quadcopters' flight, shortened to QUICK_FLIGHT (every phase of Figure 4)."""
    plan, ref = _interpreted(path.name)
    fused = FusedSimulation(plan).run()
    assert np.array_equal(ref.time, fused.time)
    a, b = ref.table(), fused.table()
    assert a.shape == b.shape
    # bitwise, except where math.tan/atan/asin and numpy's differ by an ulp (closed loops carry it on)
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", QUADCOPTERS[:2])  # with true states; quad_fl_sensors flies on estimates
def test_the_quick_flight_goes_through_every_phase_of_figure_4(name):
    """What makes QUICK_FLIGHT a stand-in for the 25 s script: each phase really happens."""
    rec = FusedSimulation(_shipped_plan(DIAGRAMS / name)).run()
    tilt_max = np.radians(30.0)
    assert rec["z_d"].max() == pytest.approx(0.3) and rec["z"].max() > 0.25              # climbed
    assert rec["psi_d"].min() == pytest.approx(-np.radians(13.5)) and rec["psi"].min() < -0.2   # yawed
    assert rec["phi_d"].max() == pytest.approx(tilt_max)                                 # tilted to the limit
    assert rec["theta_d"].max() == pytest.approx(0.6 * tilt_max)                         # ... on both axes
    assert np.hypot(rec["x"][-1], rec["y"][-1]) > 0.3                                    # and flew off
    held = rec.time > 1.2                                                                # released:
    assert (rec["phi_d"][held] < 0).all() and (rec["theta_d"][held] < 0).all()           # position hold brakes


def test_generated_code_is_straight_line_for_a_simple_diagram():
    src = generate(compile(load(DIAGRAMS / "mass_spring.yaml"))).source
    assert "def step(t, k, X, XD, H, HOST, R):" in src
    assert ".output(" not in src and ".derivative(" not in src   # no per-block dispatch
    assert "(-4.0) * s0_0" in src                                  # params are literals


def test_fused_matches_bitwise_on_mass_spring_and_is_identical_after_restore():
    plan, ref = _interpreted("mass_spring.yaml")
    sim = FusedSimulation(plan)
    out = sim.run()
    assert np.array_equal(ref.table(), out.table())
    sim.reset()
    sim.step(1234)
    snap = sim.snapshot()
    first = sim.run()
    sim.restore(snap)
    again = sim.run()
    assert np.array_equal(first.table(), again.table())
    assert np.array_equal(first.table(), ref.table()[1234:])


def test_embedding_api_is_the_same(diagram_text):
    d = diagram_text("""
    blockrun: 1
    simulation: {dt: 0.1, solver: euler}
    blocks:
      u: {type: Inport, value: 0.0}
      x: {type: Integrator, inputs: [u]}
      y: {type: Outport, inputs: [x]}
      u_now: {type: Outport, inputs: [u]}
    """)
    plan = compile(d)
    for cls in (Simulation, FusedSimulation):
        sim = cls(plan)
        assert sim.output("y") == 0.0
        sim.set_input("u", 2.0)
        assert sim.output("u_now") == 2.0
        sim.step(5)
        assert sim.output("y") == pytest.approx(1.0)
        assert sim.signal("x.out") == pytest.approx(1.0)
        sim.set_input("u", -1.0)
        sim.step(2)
        assert sim.output("y") == pytest.approx(0.8) and sim.t == pytest.approx(0.7)
        with pytest.raises(KeyError):
            sim.set_input("nope", 1.0)
        with pytest.raises(KeyError):
            sim.output("nope")


def test_batch_mode_equals_separate_runs():
    d = load(DIAGRAMS / "pid_first_order.yaml")
    sets = [{"Kp": 0.5}, {"Kp": 1.2, "Ki": 1.0}, {"Kp": 2.0, "tau": 0.2}]
    # 1 s of the step response (the shipped 5 s repeat the same code on a settled loop)
    batch_sim = FusedSimulation(compile(d, batch=sets, t_end=1.0))
    assert "batch" in batch_sim.code.source.splitlines()[0]
    batch = batch_sim.run()
    for i, s in enumerate(sets):
        single = Simulation(compile(d, params=s, t_end=1.0)).run()
        np.testing.assert_allclose(batch.column("y")[:, i], single["y"], rtol=1e-12, atol=1e-12)


def test_fault_in_fused_code_is_reported_like_the_interpreter(diagram_text):
    d = diagram_text("""
    blockrun: 1
    simulation: {t_end: 1.0, dt: 0.01}
    blocks:
      r: {type: Ramp, slope: -1.0, start: 0.5, initial: 0.0}
      q: {type: Sqrt, inputs: [r]}
      y: {type: Integrator, inputs: [q]}
    record: {y: y}
    """)
    plan = compile(d)
    faults = []
    for cls in (Simulation, FusedSimulation):
        with pytest.raises(SimulationFault) as err:
            cls(plan).run()
        faults.append((err.value.block, err.value.port, err.value.step))
    assert faults[0] == faults[1] and faults[0][:2] == ("q", "out")


def test_cli_backends_write_the_same_csv(tmp_path):
    path = str(DIAGRAMS / "sampled_pi.yaml")
    assert main(["run", path, "--out", str(tmp_path / "f"), "--quiet"]) == 0
    assert main(["run", path, "--out", str(tmp_path / "i"), "--quiet", "--backend", "interpreted"]) == 0
    assert (tmp_path / "f" / "signals.csv").read_text() == (tmp_path / "i" / "signals.csv").read_text()


def test_cli_compile_prints_the_generated_code(capsys):
    assert main(["compile", str(DIAGRAMS / "mass_spring.yaml"), "--emit", "python"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("# generated by blockrun for diagram 'mass_spring'")
    import builtins
    builtins.compile(out, "<emitted>", "exec")  # it is valid Python (the engine's compile is imported)


def test_unused_blocks_are_not_computed_but_can_still_be_observed(diagram_text):
    d = diagram_text("""
    blockrun: 1
    simulation: {t_end: 0.1, dt: 0.01}
    blocks:
      c:    {type: Constant, value: 2.0}
      x:    {type: Integrator, inputs: [c]}
      side: {type: Gain, gain: 3.0, inputs: [x]}
      z:    {type: ZeroOrderHold, sample_time: 0.03, inputs: [x]}
      zz:   {type: Gain, gain: 10.0, inputs: [z]}
    record: {x: x}
    """)
    plan = compile(d)
    code = generate(plan)
    step_src = code.source.split("def record_now")[0]
    assert "# side (Gain)" not in step_src          # feeds nothing that is recorded or integrated
    assert "# z (ZeroOrderHold)" in step_src        # sampled: runs at its hits for later observers
    fused, ref = FusedSimulation(plan), Simulation(plan)
    for n in (4, 3, 1):
        fused.step(n)
        ref.step(n)
        for name in ("side.out", "z.out", "zz.out"):
            assert fused.signal(name) == pytest.approx(ref.signal(name), abs=1e-15), (name, fused.t)


def test_math_error_in_an_unused_value_does_not_stop_the_fused_run(diagram_text):
    """The interpreter carries on with a NaN nobody records; so must the fused backend."""
    d = diagram_text("""
    blockrun: 1
    simulation: {t_end: 0.1, dt: 0.01}
    blocks:
      r:   {type: Ramp, slope: -1.0, start: 0.05, initial: 0.0}
      q:   {type: Sqrt, inputs: [r]}
      sel: {type: Switch, inputs: [q, never, zero]}      # never selects the NaN
      never: {type: Compare, op: ">", constant: 1.0, inputs: [r]}
      zero: {type: Constant, value: 0.0}
      y:   {type: Integrator, inputs: [one]}
      one: {type: Constant, value: 1.0}
    record: {y: y, sel: sel}
    """)
    plan = compile(d)
    assert "math.sqrt" in generate(plan).source    # scalar code raises at r < 0 ...
    ref = Simulation(plan).run()
    fused = FusedSimulation(plan).run()             # ... and the interpreter takes those steps
    np.testing.assert_array_equal(ref.table(), fused.table())
    assert ref["sel"].max() == 0.0


def test_signals_too_wide_for_generated_code_run_interpreted(tmp_path, monkeypatch, capsys):
    """One generated line per element made a 100,000-element signal take 8-24 s and GBs to
    generate: above MAX_FUSED_ELEMENTS the default backend runs the interpreter and says so,
    run.json records what ran, and numba refuses with the reason."""
    import json

    from blockrun.engine.plan import codegen, sizecheck
    from blockrun.engine.app.cli import main
    monkeypatch.setattr(sizecheck, "MAX_FUSED_ELEMENTS", 6)  # what check_size reads
    path = tmp_path / "wide.yaml"
    path.write_text("blockrun: 1\nsimulation: {t_end: 0.01, dt: 0.001}\nblocks:\n"
                    "  c: {type: Constant, value: [1.0, 2.0, 3.0]}\n  g: {type: Gain, gain: 2.0, inputs: [c]}\n"
                    "  s: {type: Sum, signs: '+', inputs: [g]}\nrecord: {g: g}\n")
    plan = compile(load(path))
    with pytest.raises(codegen.CodeTooLarge, match="7 elements; fused code .* up to 6"):
        FusedSimulation(plan)
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert "running the interpreter" in capsys.readouterr().err
    info = json.loads((tmp_path / "o" / "run.json").read_text())
    assert info["backend"] == "interpreted" and info["status"] == "ok"
    lines = (tmp_path / "o" / "signals.csv").read_text().splitlines()
    assert lines[-1].split(",")[1:] == ["2.0", "4.0", "6.0"]
    assert main(["run", str(path), "--out", str(tmp_path / "n"), "--backend", "numba"]) == 2
    assert "--backend numba: the diagram's signals have 7 elements" in capsys.readouterr().err
