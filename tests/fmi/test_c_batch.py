"""The C backend on batches (N > 1): each instance is stepped alone by the scalar C code, the
params that differ between instances read from its row of P, so instance i of a batch is, bit
for bit, the run of instance i alone (and so the fused backend's run of it alone)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import compile, load
from blockrun.engine.backends.c_backend import CSimulation
from blockrun.engine.backends.fused import FusedSimulation
from blockrun.engine.plan.ccode import generate_c

from ..conftest import NOISY_INSTANCES as INSTANCES  # the `noisy` fixture's: gains, seeds, a bool

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("c-batch-cache")


def test_each_instance_of_a_batch_is_its_run_alone_bit_for_bit(noisy, cache):
    batch = CSimulation(compile(noisy, batch=INSTANCES), cache_dir=cache)
    rec = batch.run()
    assert rec.column("x").shape == (301, 5)
    for i, ov in enumerate(INSTANCES):
        plan = compile(noisy, params=ov)
        alone, fused = CSimulation(plan, cache_dir=cache).run(), FusedSimulation(plan).run()
        assert np.array_equal(alone.table(), rec.table(i)), f"instance {i}"
        assert np.array_equal(fused.table(), rec.table(i)), f"instance {i}"
    assert len({rec.table(i)[-1, 1] for i in range(5)}) == 5     # the instances really differ
    assert batch.x.shape == (5, 1) and np.array_equal(batch.x[:, 0], rec.column("x")[-1].reshape(-1))


def test_the_params_that_differ_are_read_from_p_and_the_others_are_literals(noisy):
    code = generate_c(compile(noisy, batch=INSTANCES))
    (table,) = code.columns
    assert table.shape == (5, 3)    # k, the seed (its bits) and the constant; nothing uniform
    columns = sorted(map(tuple, table.T.tolist()))
    assert tuple(0.5 + 0.25 * i for i in range(5)) in columns and tuple(0.1 * (i % 3) for i in range(5)) in columns
    assert any(np.array_equal(np.array(c).view(np.uint64), 7 * np.arange(5)) for c in columns)
    assert "br_run_batch" in code.source and "br_observe_batch" in code.source
    assert "run_batch" not in generate_c(compile(noisy)).source   # one instance: the code as it was


def test_record_every_chunks_and_signal_reads_of_a_batch(noisy, cache):
    plan = compile(noisy, batch=INSTANCES)
    whole = CSimulation(plan, cache_dir=cache).run()
    sim = CSimulation(plan, cache_dir=cache)
    sim.CHUNK = 7                       # chunk boundaries inside the recorded rows
    every = sim.run(record_every=3)
    assert np.array_equal(every.table(), whole.table()[::3])
    sim = CSimulation(plan, cache_dir=cache)
    sim.step(10)
    for i, ov in enumerate(INSTANCES):
        alone = FusedSimulation(compile(noisy, params=ov))
        alone.step(10)
        assert np.array_equal(sim.signal("sens")[i], alone.signal("sens"))
    assert sim.signals(["x", "c"]).shape == (5, 2)


def test_a_monte_carlo_of_the_flagship_on_c_is_each_draw_alone(cache):
    d = load(ROOT / "diagrams" / "quad_fl_sensors.yaml")
    draws = [{"m": 5.0 + 0.1 * i, "imu.seed": 11 + i, "gps.seed": 2 ** 52 + i} for i in range(3)]
    rec = CSimulation(compile(d, batch=draws, t_end=0.5), cache_dir=cache).run()
    for i, ov in enumerate(draws):
        alone = CSimulation(compile(d, params=ov, t_end=0.5), cache_dir=cache).run()
        assert np.array_equal(alone.table(), rec.table(i)), f"draw {i}"


def test_integer_params_are_kept_exactly_to_the_largest_seed(noisy, cache):
    """Integers ride in the 64 bits of their P cell: the largest seeds give each instance its
    own noise, as run alone."""
    draws = [{"sens.seed": 2 ** 53 - 1}, {"sens.seed": 2 ** 53 - 3}, {"sens.seed": 2 ** 52 + 1}]
    rec = CSimulation(compile(noisy, batch=draws), cache_dir=cache).run()
    for i, ov in enumerate(draws):
        assert np.array_equal(FusedSimulation(compile(noisy, params=ov)).run().table(), rec.table(i)), ov
    assert len({rec.table(i)[-1, 1] for i in range(3)}) == 3
