"""Trigonometric blocks: Sin, Cos, Tan, Asin, Acos, Atan, Atan2, against hand-computed values."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockrun.engine import ShapeError
from blockrun.engine.testing import BlockUnderTest

PI = math.pi

# (block, input, expected output), the expected values from the unit circle
SCALAR_CASES = [
    ("Sin", 0.0, 0.0), ("Sin", PI / 6, 0.5), ("Sin", PI / 2, 1.0), ("Sin", -PI / 2, -1.0),
    ("Cos", 0.0, 1.0), ("Cos", PI / 3, 0.5), ("Cos", PI, -1.0),
    ("Tan", 0.0, 0.0), ("Tan", PI / 4, 1.0), ("Tan", -PI / 4, -1.0),
    ("Asin", 0.5, PI / 6), ("Asin", 1.0, PI / 2), ("Asin", -1.0, -PI / 2),
    ("Acos", 0.5, PI / 3), ("Acos", 1.0, 0.0), ("Acos", -1.0, PI),
    ("Atan", 1.0, PI / 4), ("Atan", -1.0, -PI / 4), ("Atan", 0.0, 0.0),
]


@pytest.mark.parametrize("kind, value, expected", SCALAR_CASES)
def test_unary_scalar(kind, value, expected):
    b = BlockUnderTest(kind)
    assert b.out_shapes == [()]
    assert b.output(value) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize("kind, values, expected", [
    ("Sin", [0.0, PI / 6, PI / 2], [0.0, 0.5, 1.0]),
    ("Cos", [0.0, PI / 3, PI], [1.0, 0.5, -1.0]),
    ("Tan", [0.0, PI / 4, -PI / 4], [0.0, 1.0, -1.0]),
    ("Asin", [0.0, 0.5, -1.0], [0.0, PI / 6, -PI / 2]),
    ("Acos", [1.0, 0.5, 0.0], [0.0, PI / 3, PI / 2]),
    ("Atan", [0.0, 1.0, -1.0], [0.0, PI / 4, -PI / 4]),
])
def test_unary_vector(kind, values, expected):
    b = BlockUnderTest(kind, in_shapes=[(3,)])
    assert b.out_shapes == [(3,)]
    np.testing.assert_allclose(b.output(values), expected, atol=1e-15)


@pytest.mark.parametrize("kind", ["Sin", "Cos", "Tan", "Asin", "Acos", "Atan"])
def test_unary_batch(kind):
    b = BlockUnderTest(kind, [{}, {}, {}])
    got = b.output_batch(np.array([0.0, 0.5, -0.25]))[0]
    assert got.shape == (3,)
    BlockUnderTest.batch_invariant(kind, [{}, {}, {}], inputs=[[0.1], [0.5], [-0.9]])
    BlockUnderTest.batch_invariant(kind, [{}, {}, {}], in_shapes=[(2,)],
                                   inputs=[[[0.1, 0.2]], [[0.5, 0.0]], [[-0.9, 1.0]]])


def test_batch_values_per_instance():
    b = BlockUnderTest("Sin", [{}, {}, {}])
    np.testing.assert_allclose(b.output_batch(np.array([0.0, PI / 6, PI / 2]))[0], [0.0, 0.5, 1.0], atol=1e-15)


@pytest.mark.parametrize("kind, value", [("Asin", 1.5), ("Asin", -1.0000001), ("Acos", 2.0), ("Acos", -1.01)])
def test_arc_functions_outside_domain_give_nan_not_a_clip(kind, value):
    b = BlockUnderTest(kind, in_shapes=[(2,)])
    with np.errstate(invalid="ignore"):
        got = b.output([value, 0.5])
    assert np.isnan(got[0])
    assert not np.isnan(got[1])


@pytest.mark.parametrize("kind", ["Sin", "Cos", "Tan", "Asin", "Acos", "Atan", "Atan2"])
def test_no_params(kind):
    with pytest.raises(ValidationError):
        BlockUnderTest(kind, {"gain": 1.0})


def test_ports():
    assert [p.name for p in BlockUnderTest("Cos").block.input_ports()] == ["in"]
    assert [p.name for p in BlockUnderTest("Atan2", in_shapes=[(), ()]).block.input_ports()] == ["y", "x"]


# -- Atan2 ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("y, x, expected", [
    (1.0, 1.0, PI / 4), (1.0, -1.0, 3 * PI / 4), (-1.0, -1.0, -3 * PI / 4), (-1.0, 1.0, -PI / 4),
    (0.0, -1.0, PI), (1.0, 0.0, PI / 2), (-2.0, 0.0, -PI / 2), (0.0, 0.0, 0.0), (0.0, 3.0, 0.0),
])
def test_atan2_scalar_quadrants(y, x, expected):
    assert BlockUnderTest("Atan2").output(y, x) == pytest.approx(expected, abs=1e-15)


def test_atan2_vector_and_broadcast():
    b = BlockUnderTest("Atan2", in_shapes=[(3,), (3,)])
    np.testing.assert_allclose(b.output([1.0, 1.0, -1.0], [1.0, -1.0, -1.0]),
                               [PI / 4, 3 * PI / 4, -3 * PI / 4])
    b = BlockUnderTest("Atan2", in_shapes=[(), (2,)])
    assert b.out_shapes == [(2,)]
    np.testing.assert_allclose(b.output(1.0, [1.0, -1.0]), [PI / 4, 3 * PI / 4])
    b = BlockUnderTest("Atan2", in_shapes=[(2,), ()])
    np.testing.assert_allclose(b.output([1.0, -1.0], -1.0), [3 * PI / 4, -3 * PI / 4])


def test_atan2_batch():
    b = BlockUnderTest("Atan2", [{}, {}, {}])
    got = b.output_batch(np.array([1.0, 0.0, -1.0]), np.array([0.0, -1.0, -1.0]))[0]
    np.testing.assert_allclose(got, [PI / 2, PI, -3 * PI / 4])
    BlockUnderTest.batch_invariant("Atan2", [{}, {}, {}], inputs=[[1.0, 2.0], [0.0, -1.0], [-3.0, 0.5]])
    BlockUnderTest.batch_invariant("Atan2", [{}, {}, {}], in_shapes=[(), (2,)],
                                   inputs=[[1.0, [2.0, -1]], [0.0, [-1.0, 1]], [-3.0, [0.5, 0]]])


def test_atan2_mismatched_vector_lengths():
    with pytest.raises(ShapeError):
        BlockUnderTest("Atan2", in_shapes=[(2,), (3,)])
