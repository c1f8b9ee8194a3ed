"""FMU block: hand-computed values on scalar, vector, bool and batched ports (the FMUs are
exported from small diagrams by `blockrun export fmu`; the round trip against a Subsystem and
the errors are in tests/fmi/test_fmu_block*.py)."""
from __future__ import annotations

import numpy as np
import pytest

from blockrun.engine import FusedSimulation, Simulation, compile, load_text
from blockrun.engine.testing import BlockUnderTest

TWICE = """\
blockrun: 1
name: twice
params: {k: 2.0}
simulation: {t_end: 1.0, dt: 0.1}
blocks:
  u: {type: Inport, shape: [SHAPE]}
  flag: {type: Inport, dtype: bool}
  g: {type: Gain, gain: k, inputs: [u]}
  n: {type: Logic, op: not, inputs: [flag]}
record:
  y: g
  not_flag: n
"""


@pytest.fixture(scope="module", params=["", "3"], ids=["scalar", "vector"])
def twice(request, fmu_of):
    return fmu_of(TWICE.replace("SHAPE", request.param), "twice"), request.param


def _host(fmu, value: str, flag: str = "true") -> str:
    return f"""
blockrun: 1
name: host
params: {{kf: 2.0}}
simulation: {{t_end: 0.3, dt: 0.1}}
blocks:
  c: {{type: Constant, value: {value}}}
  b: {{type: Constant, value: 1.0}}
  on: {{type: Compare, op: ">", constant: 0.5, inputs: [b]}}
  fmu: {{type: FMU, path: {fmu}, params: {{k: kf}}, inputs: {{u: c, flag: on}}}}
record:
  y: fmu.y
  not_flag: fmu.not_flag
"""


def test_outputs_are_the_fmus_after_the_step_that_ended_at_t(twice):
    fmu, shape = twice
    value = "[1.0, -2.0, 0.5]" if shape else "3.0"
    rec = Simulation(compile(load_text(_host(fmu, value)))).run()
    u = np.array([1.0, -2.0, 0.5]) if shape else np.array(3.0)
    # t = 0: after initialisation, from the inputs' start values (u = 0, flag = false)
    np.testing.assert_array_equal(rec["y"][0], 0 * u)
    assert rec["not_flag"][0] == 1.0
    for k in (1, 2, 3):  # then 2 u and not(true), one communication step after they were set
        np.testing.assert_array_equal(rec["y"][k], 2.0 * u)
        assert rec["not_flag"][k] == 0.0


def test_ports_follow_the_model_description(twice):
    fmu, shape = twice
    blk = BlockUnderTest("FMU", {"path": str(fmu)}).block
    assert [(p.name, p.dtype, p.shape, p.feedthrough) for p in blk.input_ports()] == [
        ("u", "float", (3,) if shape else (), False), ("flag", "bool", (), False)]
    assert [(p.name, p.dtype, p.shape) for p in blk.output_ports()] == [
        ("y", "float", (3,) if shape else ()), ("not_flag", "bool", ())]


def test_a_batch_gives_each_row_its_params(twice):
    fmu, shape = twice
    d = load_text(_host(fmu, "3.0" if not shape else "[1.0, 1.0, 1.0]"))
    for backend in (Simulation, FusedSimulation):
        rec = backend(compile(d, batch=[{"kf": 1.0}, {"kf": -4.0}, {"kf": 0.5}])).run()
        y = rec["y"][-1].reshape(3, -1)[:, 0]
        np.testing.assert_array_equal(y, np.array([1.0, -4.0, 0.5]) * (1.0 if shape else 3.0))


def _variable(name: str, type_: str = "Real", ref: int = 1, unit: str | None = None, declared: str | None = None):
    from types import SimpleNamespace
    return SimpleNamespace(name=name, type=type_, valueReference=ref, unit=unit, description=None,
                           declaredType=SimpleNamespace(unit=declared) if declared else None)


def test_port_names_vectors_and_units_from_variable_names():
    from blockrun.blocks.fmu import FmuError, _group
    found = _group([_variable("sticks.left_x", unit="m"), _variable("der(x)", declared="m/s"),
                    _variable("x[2]", ref=3), _variable("x[1]", ref=2), _variable("y[1]", ref=4),
                    _variable("y[3]", ref=5), _variable("n", "Integer", 6), _variable("z[1]", ref=7)], "outputs")
    assert [(v.port, v.shape, v.dtype, v.unit) for v in found] == [
        ("sticks_left_x", (), "float", "m"), ("der_x", (), "float", "m/s"), ("x", (2,), "float", ""),
        ("y_1", (), "float", ""), ("y_3", (), "float", ""), ("n", (), "int", ""), ("z", (1,), "float", "")]
    assert [r for _, r in found[2].refs] == [2, 3]  # x[1], x[2] in index order
    with pytest.raises(FmuError, match="'a.b' and 'a_b' both become the port name 'a_b'"):
        _group([_variable("a.b"), _variable("a_b")], "inputs")
    with pytest.raises(FmuError, match="type String"):
        _group([_variable("s", "String")], "inputs")
