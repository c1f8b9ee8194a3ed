"""The embedding API's way in (`start`) and its reads: a read reflects the state it is made
in (after a step, an input, a restore or a state set), on every backend alike, and
`signals` reads several at once exactly as one by one."""
from __future__ import annotations

import numpy as np
import pytest

from blockrun.engine import FusedSimulation, Simulation, compile, load, start
from blockrun.engine.backends.numba_backend import NumbaSimulation

CART = "diagrams/cart.yaml"


@pytest.fixture(scope="module")
def cart_plan():
    return compile(load(CART))


@pytest.fixture(scope="module")
def quad_plan():
    return compile(load("diagrams/quad_fl.yaml"), t_end=0.5)


def test_start_gives_the_fused_backend_by_default_and_the_others_by_name(cart_plan):
    assert isinstance(start(cart_plan), FusedSimulation)
    assert isinstance(start(cart_plan, backend="interpreted"), Simulation)
    assert isinstance(start(cart_plan, backend="numba"), NumbaSimulation)
    with pytest.raises(ValueError, match="fused, numba, interpreted"):
        start(cart_plan, backend="fast")


@pytest.mark.parametrize("backend", ["fused", "interpreted", "numba"])
def test_a_read_sees_the_step_the_input_and_the_restore_it_follows(cart_plan, backend):
    sim = start(cart_plan, backend=backend)
    ref = Simulation(cart_plan)
    assert sim.output("velocity") == 0.0
    for s in (sim, ref):
        s.set_input("force", 2.0)
        s.step(10)
    assert sim.output("velocity") == ref.output("velocity") > 0.0    # the step is seen
    here = sim.snapshot()
    v10 = sim.output("velocity")
    sim.step(5)
    assert sim.output("velocity") > v10
    sim.restore(here)
    assert sim.output("velocity") == v10                               # the restore is seen
    # an input changes signals downstream of it in the same step, before any step
    assert sim.signal("force") == 2.0
    sim.set_input("force", -3.0)
    assert sim.signal("force") == -3.0
    sim.set_state(ref.get_state())
    assert sim.output("position") == ref.output("position")           # a state set is seen


@pytest.mark.parametrize("backend", ["fused", "interpreted", "numba"])
def test_signals_reads_several_at_once_as_one_by_one(quad_plan, backend):
    sim = start(quad_plan, backend=backend)
    sim.step(200)
    names = ["z", "psi", "quad.position", "quad.angles"]
    one_by_one = np.concatenate([np.atleast_1d(np.asarray(sim.signal(n) if "." in n else sim.output(n), float))
                                 for n in names])
    together = sim.signals(names)
    assert together.shape == (1 + 1 + 3 + 3,) and together.dtype == np.float64
    assert (together == one_by_one).all()
    with pytest.raises(KeyError, match="no Outport, record column or signal named 'nope'"):
        sim.signals(["z", "nope"])


def test_signals_of_a_batch_has_one_row_per_instance(cart_plan):
    plan = compile(load(CART), batch=[{"m": 1.0}, {"m": 2.0}])
    for sim in (start(plan), Simulation(plan)):
        sim.set_input("force", [1.0, 1.0])
        sim.step(50)
        table = sim.signals(["position", "velocity"])
        assert table.shape == (2, 2)
        assert (table[:, 1] == sim.output("velocity")).all() and table[0, 1] > table[1, 1]


def test_fused_reads_return_the_interpreters_types(quad_plan):
    fused, ref = FusedSimulation(quad_plan), Simulation(quad_plan)
    fused.step(3), ref.step(3)
    for name in ("quad.position", "z"):
        a = fused.signal(name) if "." in name else fused.output(name)
        b = ref.signal(name) if "." in name else ref.output(name)
        assert type(a) is type(b) and np.shape(a) == np.shape(b) and np.array_equal(a, b)
    a = fused.signal("quad.position")
    a[0] = 99.0                                           # a read is the caller's copy
    assert fused.signal("quad.position")[0] != 99.0
