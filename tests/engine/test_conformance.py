"""Every registered block type on every backend, compared with the interpreter.

Driven by the registry (third-party entry-point blocks included): each block type gets
generated inputs of its ports' shapes and dtypes (smooth signals in (0.1, 0.9)) and all of
them run together in one diagram, on the interpreter, fused scalar code (N = 1), fused batch
code (N = 3, per-instance inputs), numba and C. Every output must agree bit for bit, or within
the block's declared ``max_ulps`` (with its ``ulps_reason``). A block declared `not_traced`
without hand-written emitters is called through numpy by fused code and refused by numba,
which is checked too. Short runs: 20 RK4 steps.
"""
from __future__ import annotations

import numpy as np
import pytest

from blockrun.engine.backends import conformance
from blockrun.engine.backends.c_backend import CSimulation
from blockrun.engine.backends.numba_backend import BackendUnavailable, NumbaSimulation
from blockrun.engine.model import registry
from blockrun.engine.plan.codegen import generate
from blockrun.engine.testing import assert_backends_agree

TYPES = {n: c for n, c in registry.all_types().items() if not c.structural}
CASES = conformance.cases(TYPES)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return conformance.runs(CASES, numba_cache=tmp_path_factory.mktemp("numba"), c_cache=tmp_path_factory.mktemp("c"))


def test_every_registered_block_is_exercised():
    covered = {c["type"] for c in CASES}
    exempt = {n for n, c in TYPES.items() if c.conformance_exempt}  # each says why (Block.conformance_exempt)
    missing = sorted(set(TYPES) - covered - exempt)
    assert not missing, (f"{missing}: no generated inputs (scalar, vector of 3 or 4) compile with the "
                         "class's `example` params: give the class an `example` that does")


@pytest.mark.parametrize("backend", conformance.BACKENDS)
def test_backends_agree_with_the_interpreter(runs, backend):
    assert backend in runs
    found = conformance.disagreements(runs, backend)
    assert not found, "\n".join(found)


def test_numba_and_c_refuse_a_block_that_is_called_through_numpy(monkeypatch):
    """No library block is called through numpy since the sensors' noise is traced; a block that
    declares `not_traced` (here Abs, told so) is refused by numba and C, naming it."""
    cls = registry.get("Abs")
    monkeypatch.setattr(cls, "not_traced", "a test's declaration")
    assert conformance.calls_numpy(cls)
    (case,) = conformance.cases(["Abs"])[:1]
    plan = conformance.plan_of([case])
    for backend in (NumbaSimulation, CSimulation):
        with pytest.raises(BackendUnavailable, match="Abs"):
            backend(plan)


def test_the_sensors_and_the_kalman_filter_run_on_every_backend():
    numba_types = {c["type"] for c in CASES if not conformance.calls_numpy(TYPES[c["type"]])}
    wanted = {"IMU", "GPS", "Barometer", "Magnetometer", "PositionSensor", "AttitudeSensor",
              "AngularRateSensor", "KalmanFilter"}
    assert wanted <= numba_types
    # with noise: the navigation sensors by default, the virtual ones by their `example`
    for c in CASES:
        if c["type"] in wanted - {"KalmanFilter"}:
            spec = next(b for b in c["blocks"].values() if b["type"] == c["type"])
            cls = TYPES[c["type"]]
            std = spec.get("noise_std", cls.Params.model_fields["noise_std"].default if "noise_std" in
                           cls.Params.model_fields else cls.Params.model_fields["gyro_noise_density"].default
                           if c["type"] == "IMU" else cls.Params.model_fields["position_std"].default)
            assert np.any(np.asarray(std) != 0), c["type"]


def test_every_traced_block_has_c_code():
    """The sensors' noise draw (ops.gaussian, uint64 hashing) and sample count (round(t / Ts))
    are translated too: the C backend runs every case numba runs (in `runs`, bit for bit)."""
    refused = {c["type"]: conformance.c_refuses(c) for c in CASES if not conformance.calls_numpy(TYPES[c["type"]])}
    assert {name: why for name, why in refused.items() if why} == {}


def test_generated_code_calls_numpy_only_for_declared_blocks():
    plan = conformance.plan_of(CASES)
    source = generate(plan).source
    calling = sorted({nd.type for nd in plan.nodes if f"_b{nd.index}." in source})
    assert calling == sorted({c["type"] for c in CASES if conformance.calls_numpy(TYPES[c["type"]])})


def test_declared_ulps_say_why():
    assert [n for n, c in TYPES.items() if c.max_ulps and not c.ulps_reason.strip()] == []


def test_the_block_authors_check_reports_a_disagreement(monkeypatch):
    """`assert_backends_agree`, the third-party author's form of this test, fails when generated
    code and the interpreter differ: here the interpreter's Abs is made to return -|in|."""
    cls = registry.get("Abs")
    assert_backends_agree("Abs", numba=False, c=False)
    traced = cls.output
    monkeypatch.setattr(cls, "output", lambda self, t, u, x, xd, p: -traced(self, t, u, x, xd, p)
                        if isinstance(u[0], np.ndarray) else traced(self, t, u, x, xd, p))
    with pytest.raises(AssertionError, match="Abs blk0.out on fused scalar"):
        assert_backends_agree("Abs", numba=False, c=False)
