"""The FMU block: a diagram exported with `blockrun export fmu` and run through the FMU block
inside another diagram gives what including the same diagram as a Subsystem gives.

Comparison, exact by design. The cart (diagrams/cart.yaml) has no direct feedthrough: its
outputs x and v at t_k depend on the state only, and the state at t_k on the force held over
each step (a ZeroOrderHold of a sine: the Subsystem's solver stages and the FMU see the same
value). An FMU block's outputs at t_k are the FMU's after the step that ended at t_k, from the
inputs set at t_(k-1): for the cart that is the Subsystem's output at t_k itself. For the
`scale` diagram (y = k u, direct feedthrough) the FMU block's output at t_k is the Subsystem's
at t_(k-1): the documented one-step delay. The FMU's C is the fused backend's code operation by
operation (docs/fmi.md), and the interpreter agrees with the fused backend bit for bit on these
blocks, so the tolerance asked for (1e-12) is met with none: the tests require equality.
"""
from __future__ import annotations

import gc
import os
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import FusedSimulation, Simulation, compile, load_text
from blockrun.engine.backends.numba_backend import BackendUnavailable, NumbaSimulation

ROOT = Path(__file__).resolve().parents[2]
CART = (ROOT / "diagrams" / "cart.yaml").read_text()

SCALE = """\
blockrun: 1
name: scale
params: {k: 2.0}
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  u: {type: Inport, shape: [3]}
  g: {type: Gain, gain: k, inputs: [u]}
  y: {type: Outport, inputs: [g]}
record:
  y: {signal: g, unit: m}
"""


def around(fmu: Path, block: str, include: str, t_end: float = 2.0, params: str = "") -> str:
    """A diagram driving `block` (an FMU block of `fmu` or a Subsystem) with held sines."""
    return f"""
blockrun: 1
name: host
params: {{kk: 1.5}}
simulation: {{t_end: {t_end}, dt: 0.01, solver: rk4}}
blocks:
  s: {{type: Sine, amplitude: 2.0, frequency: 0.8, bias: 0.3}}
  held: {{type: ZeroOrderHold, inputs: [s]}}
  plant: {{type: FMU, path: {fmu}, {params} inputs: [held]}}
  sub: {{type: Subsystem, diagram: {include}, {params} inputs: [held]}}
record:
  fmu_x: plant.x
  fmu_v: plant.v
  sub_x: sub.position
  sub_v: sub.velocity
"""


@pytest.fixture(scope="module")
def cart(fmu_of) -> Path:
    return fmu_of(CART, "cart")


def test_round_trip_without_feedthrough_equals_the_subsystem_at_every_step(cart):
    plan = compile(load_text(around(cart, "FMU", str(ROOT / "diagrams" / "cart.yaml"))))
    rec = Simulation(plan).run()
    assert len(rec) == 201 and np.abs(rec["sub_x"]).max() > 0.1
    for a, b in (("fmu_x", "sub_x"), ("fmu_v", "sub_v")):
        np.testing.assert_array_equal(rec[a], rec[b])  # |difference| = 0 <= 1e-12
    fused = FusedSimulation(plan).run()
    for col in ("fmu_x", "fmu_v"):
        np.testing.assert_array_equal(fused[col], rec[col])


def test_params_set_through_the_block_reach_the_fmu(cart):
    text = around(cart, "FMU", str(ROOT / "diagrams" / "cart.yaml"), params="params: {c: 2 * kk},")
    rec = Simulation(compile(load_text(text))).run()
    np.testing.assert_array_equal(rec["fmu_v"], rec["sub_v"])  # the Subsystem with c = 3 too
    base = Simulation(compile(load_text(around(cart, "FMU", str(ROOT / "diagrams" / "cart.yaml"))))).run()
    assert not np.array_equal(rec["fmu_v"], base["fmu_v"])


def _scale_host(fmu: Path, sub: Path, params: str = "", sample_time: str = "") -> str:
    return f"""
blockrun: 1
name: host
simulation: {{t_end: 0.5, dt: 0.01}}
blocks:
  s: {{type: Sine, amplitude: [1.0, 2.0, 3.0], frequency: 1.0}}
  plant: {{type: FMU, path: {fmu}, {params} {sample_time} inputs: [s]}}
  sub: {{type: Subsystem, diagram: {sub}, inputs: [s]}}
record:
  fmu: plant.y
  sub: sub.y
"""


@pytest.fixture(scope="module")
def scale(fmu_of, tmp_path_factory) -> tuple[Path, Path]:
    sub = tmp_path_factory.mktemp("scale") / "scale.yaml"
    sub.write_text(SCALE)
    return fmu_of(SCALE, "scale"), sub


def test_round_trip_with_feedthrough_is_the_subsystem_one_step_earlier(scale):
    fmu, sub = scale
    plan = compile(load_text(_scale_host(fmu, sub)))
    rec = Simulation(plan).run()
    assert rec["fmu"].shape == (51, 3)
    np.testing.assert_array_equal(rec["fmu"][1:], rec["sub"][:-1])
    np.testing.assert_array_equal(rec["fmu"][0], [0.0, 0.0, 0.0])  # after initialisation: u = 0
    ports = {nd.path: nd for nd in plan.nodes}["plant"]
    assert ports.in_ports == ("u",) and ports.out_ports == ("y",)
    assert plan.signals[ports.outs[0]].shape == (3,)


def test_a_changed_gain_changes_the_output_by_the_computed_amount(scale):
    fmu, sub = scale
    rec = Simulation(compile(load_text(_scale_host(fmu, sub, params="params: {k: 5.0},")))).run()
    np.testing.assert_array_equal(rec["fmu"][1:], rec["sub"][:-1] / 2.0 * 5.0)  # k 2 -> 5


def test_outputs_hold_between_communication_steps(scale):
    fmu, sub = scale
    rec = Simulation(compile(load_text(_scale_host(fmu, sub, sample_time="sample_time: 0.05,")))).run()
    y, s = rec["fmu"], rec["sub"]
    for k in range(1, 51):
        hit = (k // 5) * 5  # the last hit at or before step k
        want = s[hit - 5] if hit >= 5 else np.zeros(3)  # set at the hit before it, 5 steps earlier
        np.testing.assert_array_equal(y[k], want, err_msg=f"step {k}")


def test_a_batch_has_one_instance_per_row_with_its_own_params(scale):
    fmu, sub = scale
    text = _scale_host(fmu, sub, params="params: {k: kf},").replace("simulation:", "params: {kf: 1.0}\nsimulation:")
    d = load_text(text)
    batch = Simulation(compile(d, batch=[{"kf": 1.0}, {"kf": 3.0}, {"kf": -2.0}])).run()
    for row, kf in enumerate((1.0, 3.0, -2.0)):
        one = Simulation(compile(d, params={"kf": kf})).run()
        np.testing.assert_array_equal(batch["fmu"][:, row], one["fmu"])
    fused = FusedSimulation(compile(d, batch=[{"kf": 1.0}, {"kf": 3.0}])).run()
    np.testing.assert_array_equal(fused["fmu"][:, 1], batch["fmu"][:, 1])


def test_snapshot_restore_reset_and_two_simulations_of_one_plan(cart):
    plan = compile(load_text(around(cart, "FMU", str(ROOT / "diagrams" / "cart.yaml"))))
    sim = Simulation(plan)
    sim.step(50)
    snap = sim.snapshot()
    sim.step(30)
    later = sim.signal("plant.x")
    other = Simulation(plan)  # shares the plan's instances: each step puts the FMU where it must be
    other.step(80)
    assert other.signal("plant.x") == later == other.signal("sub.position")
    sim.restore(snap)
    sim.step(30)
    assert sim.signal("plant.x") == later
    sim.reset()
    sim.step(80)
    assert sim.signal("plant.x") == later
    fused = FusedSimulation(plan)
    fused.step(80)
    assert fused.signal("plant.x") == later


def test_numba_and_c_refuse_it_naming_the_block(scale):
    from blockrun.engine.backends.c_backend import CSimulation
    fmu, sub = scale
    plan = compile(load_text(_scale_host(fmu, sub)))
    for backend in (NumbaSimulation, CSimulation):
        with pytest.raises(BackendUnavailable, match="plant"):
            backend(plan)


def test_instances_and_the_extracted_fmu_are_freed_with_the_plan(scale):
    fmu, sub = scale
    plan = compile(load_text(_scale_host(fmu, sub)))
    runtime = {nd.path: nd for nd in plan.nodes}["plant"].p.fmu
    folder = runtime.folder
    assert os.path.isdir(folder) and all(row.instantiated for row in runtime.rows)
    rows = runtime.rows
    del plan, runtime
    gc.collect()
    assert not os.path.exists(folder)
    assert not any(row.instantiated for row in rows)
    from blockrun.blocks.fmu_runtime import _LOGS
    assert not any(row.name.encode() in _LOGS for row in rows)  # their logs are dropped with them


def test_the_drivers_replay_of_a_faulty_chunk_sets_the_fmu_back(cart):
    """A NaN elsewhere makes the run driver go back to the chunk's start and replay it step by
    step (backends/driver.py): the FMU is set back to its state there, so with on_fault="warn"
    its outputs are those of a run without the fault."""
    clean = around(cart, "FMU", str(ROOT / "diagrams" / "cart.yaml"))
    faulty = clean.replace("record:", """  t: {type: Clock}
  late: {type: Bias, bias: -1.5, inputs: [t]}
  root: {type: Sqrt, inputs: [late]}
record:
  root: root""")
    want = Simulation(compile(load_text(clean))).run()
    for backend in (Simulation, FusedSimulation):
        sim = backend(compile(load_text(faulty)))
        rec = sim.run(on_fault="warn")
        assert sim.faults > 0 and sim.first_fault.block == "root"
        np.testing.assert_array_equal(rec["fmu_x"], want["fmu_x"])
        np.testing.assert_array_equal(rec["fmu_v"], want["fmu_v"])


def test_fmpys_own_runs_after_a_freed_fmu_block_still_log_and_do_not_crash(scale, tmp_path, capfd):
    """FMPy's native log proxy calls one logger for the whole process; the FMU block's must
    outlive its instances (a freed one made FMPy's next logged message call freed memory)."""
    import gc
    import fmpy
    from fmpy.fmi1 import FMICallException
    fmu, sub = scale
    plan = compile(load_text(_scale_host(fmu, sub)))
    assert FusedSimulation(plan).run()["fmu"].shape == (51, 3)
    del plan
    gc.collect()
    with pytest.raises(FMICallException):
        fmpy.simulate_fmu(str(fmu), output_interval=0.015, stop_time=0.05)   # refused: logs why
    assert "is not a multiple of the FMU's fixed step" in capfd.readouterr().out
