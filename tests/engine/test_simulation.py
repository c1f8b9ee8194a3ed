"""Stepping semantics: multi-rate, held sources, discrete updates, snapshot/restore,
batches, embedding with Inport/Outport."""
from __future__ import annotations

import numpy as np
import pytest

from blockrun.engine import DiagramError, Simulation, compile


def test_multirate_zoh_and_unit_delay_follow_their_sample_hits(run_text):
    plan, rec = run_text("""
    blockrun: 1
    simulation: {t_end: 0.1, dt: 0.01, solver: euler}
    blocks:
      clk: {type: Clock}
      zoh: {type: ZeroOrderHold, sample_time: 0.03, inputs: [clk]}
      dly: {type: UnitDelay, sample_time: 0.02, initial: -1.0, inputs: [clk]}
    record: {t: clk, zoh: zoh, dly: dly}
    """)
    t = rec.time
    assert np.allclose(t, np.arange(11) * 0.01)
    # ZOH: value of the last hit j*0.03 <= t
    assert np.allclose(rec["zoh"], np.floor(np.round(t / 0.03, 9)) * 0.03)
    # UnitDelay at 0.02: output at hit k is the input at the previous hit; -1 before
    expected = [-1, -1, 0, 0, 0.02, 0.02, 0.04, 0.04, 0.06, 0.06, 0.08]
    assert np.allclose(rec["dly"], expected)


def test_sampled_block_output_holds_across_rk4_stages(run_text):
    """A ZOH feeding an integrator: the integral of a staircase is exact with RK4."""
    _, rec = run_text("""
    blockrun: 1
    simulation: {t_end: 1.0, dt: 0.01, solver: rk4}
    blocks:
      clk: {type: Clock}
      zoh: {type: ZeroOrderHold, sample_time: 0.1, inputs: [clk]}
      y: {type: Integrator, inputs: [zoh]}
    record: {y: y}
    """)
    # integral of the staircase 0.1*floor(t/0.1) over [0, 1] = 0.1*(0+0.1+...+0.9) = 0.45
    assert rec["y"][-1] == pytest.approx(0.45, abs=1e-12)


def test_discrete_integrator_matches_forward_euler_sum(run_text):
    _, rec = run_text("""
    blockrun: 1
    simulation: {t_end: 0.5, dt: 0.1}
    blocks:
      one: {type: Constant, value: 2.0}
      di: {type: DiscreteIntegrator, inputs: [one]}
    record: {y: di}
    """)
    assert np.allclose(rec["y"], 2.0 * np.arange(6) * 0.1)


def test_step_jumps_only_at_step_boundaries(run_text):
    _, rec = run_text("""
    blockrun: 1
    simulation: {t_end: 2.0, dt: 0.001}
    blocks:
      s: {type: Step, time: 1.0}
    record: {s: s}
    """)
    k = np.argmax(rec["s"] > 0.5)
    assert k == 1000 and rec["s"][999] == 0.0


def test_snapshot_restore_repeats_the_run_exactly(diagram_text):
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {t_end: 1.0, dt: 0.01}
    blocks:
      src: {type: Sine, frequency: 2.0}
      d:   {type: UnitDelay, sample_time: 0.05, inputs: [src]}
      x:   {type: Integrator, inputs: [e]}
      e:   {type: Sum, signs: "+-", inputs: [d, x]}
    record: {x: x, d: d}
    """))
    sim = Simulation(plan)
    sim.step(37)
    snap = sim.snapshot()
    first = sim.run()
    sim.restore(snap)
    again = sim.run()
    assert np.array_equal(first.time, again.time)
    assert np.array_equal(first["x"], again["x"]) and np.array_equal(first["d"], again["d"])
    # and a fresh run passing through the same point agrees too
    fresh = Simulation(plan)
    full = fresh.run()
    assert np.array_equal(full["x"][37:], first["x"])


def test_reset_restarts_from_the_initial_state(diagram_text):
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {t_end: 0.5, dt: 0.01}
    blocks:
      c: {type: Constant, value: 1.0}
      x: {type: Integrator, initial: 3.0, inputs: [c]}
      out: {type: Outport, inputs: [x]}
    """))
    sim = Simulation(plan)
    sim.step(50)
    assert sim.output("out") == pytest.approx(3.5)
    sim.reset()
    assert sim.t == 0.0 and sim.output("out") == 3.0


def test_embedding_inports_and_outports(diagram_text):
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {dt: 0.1, solver: euler}
    blocks:
      u: {type: Inport, value: 0.0}
      x: {type: Integrator, inputs: [u]}
      y: {type: Outport, inputs: [x]}
      u_now: {type: Outport, inputs: [u]}
    """))
    sim = Simulation(plan)
    assert sim.output("y") == 0.0
    sim.set_input("u", 2.0)
    assert sim.output("u_now") == 2.0
    sim.step(5)
    assert sim.output("y") == pytest.approx(1.0)
    assert sim.t == pytest.approx(0.5)
    sim.set_input("u", -1.0)
    sim.step(2)
    assert sim.output("y") == pytest.approx(0.8)
    with pytest.raises(KeyError, match="inputs: u"):
        sim.set_input("v", 1.0)
    with pytest.raises(ValueError, match="shape"):
        sim.set_input("u", [1.0, 2.0])
    for wrong in ("abc", None, [None], {"u": 1.0}, 1j):  # refused by type, never a silent NaN
        with pytest.raises(TypeError, match=r"input 'u' takes float numbers \(shape \(\) per instance\), got"):
            sim.set_input("u", wrong)
    assert sim.output("y") == pytest.approx(0.8)


@pytest.mark.parametrize("backend", ["interpreted", "fused"])
def test_output_reads_record_columns_when_there_is_no_outport(backend, diagram_text):
    from blockrun.engine.app.runner import simulation_for
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {dt: 0.1, solver: euler}
    blocks:
      u: {type: Constant, value: 2.0}
      x: {type: Integrator, inputs: [u]}
      y: {type: Outport, inputs: [u]}
    record: {position: x, y: x}
    """))
    sim = simulation_for(plan, backend)
    sim.step(5)
    assert sim.output("position") == pytest.approx(1.0) == sim.signal("x")
    assert sim.output("y") == 2.0  # an Outport wins over a record column of the same name
    with pytest.raises(KeyError, match="outports: y; record: position, y"):
        sim.output("z")


def test_batch_of_three_parameter_sets_equals_three_separate_runs(diagram_text):
    from pathlib import Path

    from blockrun.engine import load
    d = load(Path(__file__).resolve().parents[2] / "diagrams" / "mass_spring.yaml")
    sets = [{"w": 1.0}, {"w": 2.0, "zeta": 0.3}, {"w": 3.0, "kx.gain": "-10"}]
    batch = Simulation(compile(d, batch=sets, t_end=2.0)).run()
    assert batch.column("x").shape == (2001, 3)
    for i, s in enumerate(sets):
        single = Simulation(compile(d, params=s, t_end=2.0)).run()
        assert np.array_equal(batch.column("x")[:, i], single["x"])
        assert np.array_equal(batch.column("v")[:, i], single["v"])


def test_batch_cannot_vary_structural_parameters(diagram_text):
    d = diagram_text("""
    blockrun: 1
    blocks:
      a: {type: Constant, value: 1}
      s: {type: Sum, signs: "++", inputs: [a, a]}
    """)
    with pytest.raises(DiagramError, match="differs between batch instances"):
        compile(d, batch=[{}, {"s.signs": "+-"}])


def test_nan_stops_the_run_naming_block_port_and_time(diagram_text):
    from blockrun.engine import SimulationFault
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {t_end: 1.0, dt: 0.01}
    blocks:
      r: {type: Ramp, slope: -1.0, start: 0.5, initial: 0.0}
      q: {type: Sqrt, inputs: [r]}
      y: {type: Integrator, inputs: [q]}
    record: {y: y}
    """))
    sim = Simulation(plan)
    from blockrun.engine.output.recording import Recording
    rec = Recording(plan)
    with pytest.raises(SimulationFault) as err:
        sim.run(recording=rec)
    assert err.value.block == "q" and err.value.port == "out"
    assert 0.5 < err.value.t <= 0.52
    assert len(rec) >= 50 and np.isfinite(rec["y"]).all()


SQRT_INTO_STATE = """
blockrun: 1
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  r: {type: Ramp, slope: -1.0, start: 0.5, initial: 0.0}
  q: {type: Sqrt, inputs: [r]}
  y: {type: Integrator, inputs: [q]}
record: {y: y}
"""


@pytest.mark.parametrize("backend", ["interpreted", "fused", "numba"])
def test_step_raises_the_located_fault_once_the_state_is_nan(backend, diagram_text):
    """docs/embedding.md: numeric faults while stepping raise SimulationFault, from step() too."""
    from blockrun.engine import SimulationFault
    from blockrun.engine.app.runner import simulation_for
    sim = simulation_for(compile(diagram_text(SQRT_INTO_STATE)), backend)
    sim.step(50)                      # t = 0.5: sqrt(0) is still fine
    with pytest.raises(SimulationFault) as err:
        sim.step(10)
    assert err.value.block == "q" and err.value.port == "out", err.value
    assert 0.5 < err.value.t <= 0.61


@pytest.mark.parametrize("backend", ["interpreted", "fused"])
@pytest.mark.parametrize("t_end, message", [(float("nan"), "t_end must be a finite number of seconds, got nan"),
                                            (float("inf"), "got inf"), ("soon", "t_end must be a number of seconds"),
                                            (1e300, "steps, more than 2,000,000,000 steps")])
def test_run_to_a_t_end_that_is_not_a_time_says_so(backend, t_end, message, diagram_text):
    from blockrun.engine.app.runner import simulation_for
    sim = simulation_for(compile(diagram_text(SQRT_INTO_STATE)), backend)
    with pytest.raises(ValueError, match=message):
        sim.run(t_end=t_end)
