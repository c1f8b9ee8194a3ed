"""The numba backend on batches (N > 1): each instance runs the compiled scalar code on its own
row, the instances in parallel; the results are those of N runs of one instance, whatever the
number of threads. And host inputs (a Joystick the host drives) on every backend."""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

import numba  # noqa: F401  (the `test` extra installs it: these tests always run)

from blockrun.engine import CSimulation, FusedSimulation, Simulation, compile, load
from blockrun.engine.backends.numba_backend import NumbaSimulation
from blockrun.engine.format.diagram import load_text

from ..conftest import NOISY_INSTANCES as INSTANCES  # the `noisy` fixture's: gains, seeds, a bool

ROOT = Path(__file__).resolve().parents[2]
DIAGRAMS = ROOT / "diagrams"


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """A private numba cache for this module (the user's ~/.cache stays untouched)."""
    return tmp_path_factory.mktemp("numba-cache")


def test_a_batch_gives_each_instance_the_run_of_that_instance_alone(noisy, cache):
    batch = NumbaSimulation(compile(noisy, batch=INSTANCES), cache_dir=cache)
    rec = batch.run()
    assert rec.column("x").shape == (301, 5)
    for i, ov in enumerate(INSTANCES):
        alone = NumbaSimulation(compile(noisy, params=ov), cache_dir=cache).run()
        assert np.array_equal(alone.table(), rec.table(i)), f"instance {i}"
    assert len({rec.table(i)[-1, 1] for i in range(5)}) == 5   # the instances really differ
    assert batch.x.shape == (5, 1) and np.array_equal(batch.x[:, 0], rec.column("x")[-1].reshape(-1))


def test_a_batch_agrees_with_the_fused_batch_code(noisy, cache):
    plan = compile(noisy, batch=INSTANCES)
    fast, fused = NumbaSimulation(plan, cache_dir=cache).run(), FusedSimulation(plan).run()
    np.testing.assert_allclose(fast.table(3), fused.table(3), rtol=1e-12, atol=1e-12)
    sim = NumbaSimulation(plan, cache_dir=cache)
    sim.step(10)
    ref = Simulation(plan)
    ref.step(10)
    np.testing.assert_allclose(sim.signal("sens"), ref.signal("sens"), rtol=1e-12, atol=1e-12)
    assert sim.signals(["x", "c"]).shape == (5, 2)


@pytest.mark.parametrize("threads", [1, 2])
def test_the_number_of_threads_changes_nothing(noisy, cache, threads):
    plan = compile(noisy, batch=[{"k": 0.1 * i, "sens.seed": i} for i in range(37)])
    ref = NumbaSimulation(plan, cache_dir=cache, threads=1).run()
    rec = NumbaSimulation(plan, cache_dir=cache, threads=threads).run(record_every=3)
    assert np.array_equal(ref.column("m")[::3], rec.column("m"))
    assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS   # set back after the run


@pytest.mark.parametrize("backend", [NumbaSimulation, CSimulation], ids=["numba", "c"])
def test_host_inputs_of_a_batch_are_per_instance(cache, backend):
    plan = compile(load_text(textwrap.dedent("""\
        blockrun: 1
        name: host_batch
        simulation: {t_end: 0.1, dt: 1.0e-2}
        blocks:
          f: {type: Inport}
          x: {type: Integrator, inputs: [f]}
          y: {type: Outport, inputs: [x]}
        """), "host.yaml"), batch=3)
    sim = backend(plan, cache_dir=cache)
    sim.set_input("f", [1.0, 2.0, -3.0])
    sim.step(10)
    np.testing.assert_allclose(sim.output("y"), [0.1, 0.2, -0.3])


def test_a_host_joystick_flies_quad_fl_the_same_on_every_backend(cache):
    """set_input of a host-driven Joystick ('blockrun fly'): the same trajectory interpreted,
    fused, numba (and C, when a compiler is there)."""
    plan = compile(load(DIAGRAMS / "quad_fl.yaml"), params={"joystick.source": "input"}, t_end=0.5)
    sims = [Simulation(plan), FusedSimulation(plan), NumbaSimulation(plan, cache_dir=cache)]
    try:
        sims.append(CSimulation(plan, cache_dir=cache))
    except RuntimeError:  # BackendUnavailable: no C compiler on this machine
        pass
    states = [[] for _ in sims]
    for i in range(120):
        sticks = [0.4 * np.sin(i / 20), 0.5 if i < 60 else -0.2, 0.3 if i > 40 else 0.0, -0.1]
        for sim, seen in zip(sims, states):
            sim.set_input("joystick", sticks)
            sim.step()
            seen.append(sim.x.copy())
    ref = np.array(states[0])
    assert np.abs(ref[-1, 0, :2]).min() > 1e-4             # the sticks moved it (yaw and climb commands)
    assert np.array_equal(np.array(states[1]), ref)        # fused: bit for bit
    for seen in states[2:]:                                # compiled: math library to an ulp
        np.testing.assert_allclose(np.array(seen), ref, rtol=1e-12, atol=1e-12)
