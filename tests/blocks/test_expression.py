"""The Expression block: values, port discovery, params as constants, batches, safety."""
from __future__ import annotations

import math

import numpy as np
import pydantic
import pytest

from blockrun.engine import DiagramError, Simulation, compile, load_text
from blockrun.engine.model.params import Scope
from blockrun.engine.testing import BlockUnderTest


def make(expression, scope=None, **kw):
    from blockrun.engine.model import registry
    cls = registry.get("Expression")
    model = cls.Params.model_validate(dict(expression=expression, **kw), context={"scope": scope})
    return cls(model)


def test_ports_are_the_non_param_names_in_order_of_appearance():
    scope = Scope({"m": 5.0, "g": 9.8})
    blk = make("m * (g + a3) / (cos(phi) * cos(theta))", scope)
    assert [p.name for p in blk.input_ports()] == ["a3", "phi", "theta"]
    assert blk.params.constant_names == ["m", "g"] and blk.params.constant_values == [5.0, 9.8]


def test_explicit_ports_may_shadow_params():
    scope = Scope({"x": 1.0, "k": 2.0})
    blk = make("k * x", scope, ports=["x"])
    assert [p.name for p in blk.input_ports()] == ["x"]
    assert blk.params.constant_names == ["k"]
    with pytest.raises(pydantic.ValidationError, match="does not appear"):
        make("k * x", scope, ports=["y"])


def test_value_scalar_vector_and_constants():
    b = BlockUnderTest("Expression", expression="2 * a + b ** 2 - abs(a)", in_shapes=[(), ()])
    assert b.output(3.0, 4.0) == 2 * 3 + 16 - 3
    b = BlockUnderTest("Expression", expression="a * b", in_shapes=[(), (3,)])
    np.testing.assert_array_equal(b.output(2.0, [1.0, 2.0, 3.0]), [2.0, 4.0, 6.0])
    b = BlockUnderTest("Expression", expression="atan2(y, x) if x > 0 else -1", in_shapes=[(), ()])
    assert b.output(1.0, 1.0) == pytest.approx(math.pi / 4)
    assert b.output(1.0, -1.0) == -1.0


def test_batch_invariance_with_swept_constant():
    d = """
blockrun: 1
params: {k: 2.0}
blocks:
  a: {type: Constant, value: 3.0}
  e: {type: Expression, expression: "k * a + 1", inputs: {a: a}}
  o: {type: Outport, inputs: [e]}
"""
    batch = Simulation(compile(load_text(d), batch=[{"k": 1}, {"k": 2}, {"k": -4}])).output("o")
    np.testing.assert_array_equal(batch, [4.0, 7.0, -11.0])
    for k, v in [(1, 4.0), (2, 7.0), (-4, -11.0)]:
        assert Simulation(compile(load_text(d), params={"k": k})).output("o") == v


@pytest.mark.parametrize("bad, message", [
    ("__import__('os').system('echo hi')", "only the listed functions can be called"),
    ("__import__('os')", "unknown function '__import__'"),
    ("a.__class__", "attribute access"),
    ("[a for a in b]", "comprehensions"),
    ("a +", "invalid expression"),
])
def test_forbidden_or_malformed_expressions_are_located_errors(bad, message):
    d = f"""
blockrun: 1
blocks:
  a: {{type: Constant, value: 1.0}}
  e: {{type: Expression, expression: "{bad}", inputs: [a]}}
"""
    with pytest.raises(DiagramError) as err:
        compile(load_text(d))
    assert message in err.value.message and err.value.loc.line == 5
    assert "parameter 'expression'" in err.value.message


def test_computed_fields_cannot_be_set_by_users():
    with pytest.raises(pydantic.ValidationError, match="computed"):
        make("a", None, constant_names=["a"])


def test_shape_mismatch_between_inputs():
    from blockrun.engine import ShapeError
    with pytest.raises(ShapeError, match="do not match"):
        BlockUnderTest("Expression", expression="a + b", in_shapes=[(2,), (3,)])


def test_the_fields_the_validator_fills_in_cannot_be_written(diagram_text):
    """constant_names/constant_values come from the diagram's params: writing one is a located
    error naming it, not a silent override of the formula's constants."""
    d = diagram_text("""\
        blockrun: 1
        params: {k: 2.0}
        blocks:
          u: {type: Constant, value: 1.0}
          e: {type: Expression, expression: "k * u", constant_values: [5.0], inputs: {u: u}}
        """)
    with pytest.raises(DiagramError) as exc:
        compile(d)
    assert "'constant_values' is computed from the diagram's params; do not set it" in str(exc.value)
