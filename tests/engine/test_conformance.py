"""Every registered block type on every backend, compared with the interpreter.

Driven by the registry (third-party entry-point blocks included): each block type gets
generated inputs of its ports' shapes and dtypes (smooth signals in (0.1, 0.9)) and all of
them run together in one diagram, on the interpreter, fused scalar code (N = 1), fused batch
code (N = 3, per-instance inputs) and numba. Every output must agree bit for bit, or within
the block's declared ``max_ulps`` (with its ``ulps_reason``). A block declared `not_traced`
without hand-written emitters is called through numpy by fused code and refused by numba,
which is checked too. Short runs: 20 RK4 steps.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from blockrun.engine import DiagramError, Simulation, compile, load_text
from blockrun.engine.model import registry
from blockrun.engine.plan.codegen import generate
from blockrun.engine.backends.fused import FusedSimulation
from blockrun.engine.backends.numba_backend import BackendUnavailable, NumbaSimulation

TYPES = {n: c for n, c in registry.all_types().items() if not c.structural}
EMITS = ("emit_output", "emit_derivative", "emit_update", "emit_project")
#: per-instance offsets of every generated input in the batch run
BATCH = (0.0, -0.05, 0.05)


def _calls_numpy(cls) -> bool:
    return bool(cls.not_traced) and not any(hasattr(cls, m) for m in EMITS)


def _source(name: str, shape: tuple, dtype: str, seed: int) -> dict:
    """Blocks generating a smooth input in (0.1, 0.9) of `shape` (bool: its sign against 0.5)."""
    n = shape[0] if shape else 1
    amp = [0.4 - 0.05 * j for j in range(n)] if shape else 0.4
    bias = [0.5] * n if shape else 0.5
    blocks = {name: {"type": "Sine", "amplitude": amp, "bias": bias, "frequency": 1.3 + 0.7 * seed,
                     "phase": 0.4 * seed}}
    if dtype == "bool":
        blocks[name + "_b"] = {"type": "Compare", "op": ">", "constant": 0.5, "inputs": [name]}
    return blocks


def _case(type_name: str, cls, shape: tuple, index: int) -> dict | None:
    """The blocks that test `type_name` with undeclared input shapes set to `shape`, or None
    if the block does not compile so."""
    params = dict(cls.example)
    blk = cls(cls.Params.model_validate(params))
    blocks, wires = {}, {}
    for i, port in enumerate(blk.input_ports()):
        src = f"in{index}_{i}"
        blocks.update(_source(src, port.shape if port.shape is not None else shape,
                              "bool" if port.dtype == "bool" else "float", index + i))
        wires[port.name] = src + "_b" if port.dtype == "bool" else src
    name = f"blk{index}"
    blocks[name] = {"type": type_name, **params, **({"inputs": wires} if wires else {})}
    record = {f"{name}.{port.name}": f"{name}.{port.name}" for port in blk.output_ports()}
    try:
        compile(load_text(_doc(blocks, record), "<conformance>"))
    except DiagramError:
        return None
    return {"blocks": blocks, "record": record, "type": type_name}


def _doc(blocks: dict, record: dict) -> str:
    return json.dumps({"blockrun": 1, "name": "conformance", "simulation": {"t_end": 0.2, "dt": 0.01,
                       "solver": "rk4"}, "blocks": blocks, "record": record})


def _cases() -> list[dict]:
    cases, index = [], 0
    for type_name, cls in TYPES.items():
        found = [c for c in (_case(type_name, cls, shape, index + k) for k, shape in enumerate(((), (3,))))
                 if c is not None]
        found = found or [c for c in [_case(type_name, cls, (4,), index)] if c is not None]
        cases += found
        index += 2  # unique block names even where only the vector case compiles
    return cases


CASES = _cases()


def _plan(cases: list[dict], batch=None):
    blocks, record = {}, {}
    for c in cases:
        blocks.update(c["blocks"])
        record.update(c["record"])
    over = None
    if batch:
        over = [{f"{b}.bias": (np.asarray(spec["bias"]) + d).tolist() for b, spec in blocks.items()
                 if b.startswith("in") and spec["type"] == "Sine"} for d in BATCH]
    return compile(load_text(_doc(blocks, record), "<conformance>"), batch=over)


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Units in the last place between float64 arrays (0 where both are the same NaN or equal)."""
    ia, ib = (np.where(v.view(np.int64) < 0, np.int64(-2**63) - v.view(np.int64), v.view(np.int64))
              for v in (np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64)))
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    return np.where(same, 0, np.abs(ia.astype(object) - ib.astype(object)).astype(float))


def _disagreements(ref, out, cases: list[dict], backend: str) -> list[str]:
    found = []
    assert np.array_equal(ref.time, out.time)
    for c in cases:
        cls = TYPES[c["type"]]
        for col in c["record"]:
            a, b = np.asarray(ref.column(col)), np.asarray(out.column(col))
            if a.dtype == bool or b.dtype == bool:
                worst = float(np.sum(a.astype(bool) != b.astype(bool)))
            else:
                worst = float(_ulps(a.astype(float), b.astype(float)).max(initial=0))
            if worst > cls.max_ulps:
                found.append(f"{c['type']} {col} on {backend}: {worst:g} ulps (declared {cls.max_ulps})")
    return found


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    single, batch = _plan(CASES), _plan(CASES, batch=True)
    ref1, ref3 = Simulation(single).run(), Simulation(batch).run()
    numba_cases = [c for c in CASES if not _calls_numpy(TYPES[c["type"]])]
    numba_plan = _plan(numba_cases)
    return {
        "fused scalar": (ref1, FusedSimulation(single).run(), CASES),
        "fused batch": (ref3, FusedSimulation(batch, generate(batch, batch=True)).run(), CASES),
        "numba": (Simulation(numba_plan).run(),
                  NumbaSimulation(numba_plan, cache_dir=tmp_path_factory.mktemp("numba")).run(), numba_cases),
    }


def test_every_registered_block_is_exercised():
    covered = {c["type"] for c in CASES}
    missing = sorted(set(TYPES) - covered)
    assert not missing, (f"{missing}: no generated inputs (scalar, vector of 3 or 4) compile with the "
                         "class's `example` params: give the class an `example` that does")


@pytest.mark.parametrize("backend", ["fused scalar", "fused batch", "numba"])
def test_backends_agree_with_the_interpreter(runs, backend):
    ref, out, cases = runs[backend]
    found = _disagreements(ref, out, cases, backend)
    assert not found, "\n".join(found)


def test_numba_refuses_a_block_that_is_called_through_numpy():
    """Every registered block called through numpy (none in the library since the sensors'
    noise is traced) is refused by name; the rest run on numba in `runs`."""
    for type_name in sorted(n for n, c in TYPES.items() if _calls_numpy(c)):
        (case,) = [c for c in CASES if c["type"] == type_name][:1]
        with pytest.raises(BackendUnavailable, match=type_name):
            NumbaSimulation(_plan([case]))


def test_the_sensors_and_the_kalman_filter_run_on_every_backend():
    numba_types = {c["type"] for c in CASES if not _calls_numpy(TYPES[c["type"]])}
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


def test_generated_code_calls_numpy_only_for_declared_blocks():
    plan = _plan(CASES)
    source = generate(plan).source
    calling = sorted({nd.type for nd in plan.nodes if f"_b{nd.index}." in source})
    assert calling == sorted({c["type"] for c in CASES if _calls_numpy(TYPES[c["type"]])})


def test_declared_ulps_say_why():
    assert [n for n, c in TYPES.items() if c.max_ulps and not c.ulps_reason.strip()] == []
