"""Logic blocks: Compare, Logic, Switch, against hand-computed values."""
from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from blockrun.engine import ShapeError
from blockrun.engine.testing import BlockUnderTest


def port_names(b):
    return [p.name for p in b.block.input_ports()]


# -- Compare ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("op, expected", [
    ("<", [True, False, False]), ("<=", [True, True, False]), (">", [False, False, True]),
    (">=", [False, True, True]), ("==", [False, True, False]), ("!=", [True, False, True]),
])
def test_compare_with_constant_vector(op, expected):
    b = BlockUnderTest("Compare", op=op, constant=2.0, in_shapes=[(3,)])
    assert port_names(b) == ["in"]
    got = b.output([1.0, 2.0, 3.0])
    assert got.dtype == np.bool_
    np.testing.assert_array_equal(got, expected)


def test_compare_with_constant_scalar_and_default_op():
    b = BlockUnderTest("Compare", constant="1 + 0.5")
    assert b.output(1.6) == np.True_
    assert b.output(1.5) == np.False_
    assert b.output(-3.0) == np.False_


@pytest.mark.parametrize("op, expected", [
    ("<", [True, False, False]), ("<=", [True, True, False]), (">", [False, False, True]),
    (">=", [False, True, True]), ("==", [False, True, False]), ("!=", [True, False, True]),
])
def test_compare_two_inputs(op, expected):
    b = BlockUnderTest("Compare", op=op, in_shapes=[(3,), (3,)])
    assert port_names(b) == ["in1", "in2"]
    got = b.output([1.0, 5.0, 9.0], [2.0, 5.0, 8.0])
    assert got.dtype == np.bool_
    np.testing.assert_array_equal(got, expected)


def test_compare_two_inputs_scalar_and_broadcast():
    assert BlockUnderTest("Compare").output(2.0, 1.0) == np.True_  # in1 > in2
    assert BlockUnderTest("Compare").output(1.0, 2.0) == np.False_
    b = BlockUnderTest("Compare", op="<", in_shapes=[(), (3,)])
    assert b.out_shapes == [(3,)]
    np.testing.assert_array_equal(b.output(2.0, [1.0, 2.0, 3.0]), [False, False, True])
    b = BlockUnderTest("Compare", op="<", in_shapes=[(3,), ()])
    np.testing.assert_array_equal(b.output([1.0, 2.0, 3.0], 2.0), [True, False, False])


def test_compare_batch():
    b = BlockUnderTest("Compare", [{"op": ">="}] * 3, in_shapes=[(), ()])
    got = b.output_batch(np.array([1.0, 2.0, 3.0]), np.array([2.0, 2.0, 2.0]))[0]
    np.testing.assert_array_equal(got, [False, True, True])
    BlockUnderTest.batch_invariant("Compare", [{"op": "<"}] * 3, inputs=[[1.0, 2.0], [3.0, 2.0], [2.0, 2.0]])
    BlockUnderTest.batch_invariant("Compare", [{"op": "!=", "constant": 1.0}] * 3,
                                   inputs=[[[1.0, 0.0]], [[2.0, 1.0]], [[1.0, 1.0]]], in_shapes=[(2,)])


def test_compare_batch_with_per_instance_constants():
    params = [{"op": "<", "constant": 1.0}, {"op": "<", "constant": 2.0}, {"op": "<", "constant": 3.0}]
    b = BlockUnderTest("Compare", params)
    np.testing.assert_array_equal(b.output_batch(np.array([2.0, 2.0, 2.0]))[0], [False, False, True])
    v = BlockUnderTest("Compare", params, in_shapes=[(2,)])
    got = v.output_batch(np.array([[0.0, 1.5], [1.5, 2.5], [2.5, 3.5]]))[0]
    np.testing.assert_array_equal(got, [[True, False], [True, False], [True, False]])
    BlockUnderTest.batch_invariant("Compare", params, inputs=[[[0.0, 1.5]], [[1.5, 2.5]], [[2.5, 3.5]]],
                                   in_shapes=[(2,)])


def test_compare_errors():
    with pytest.raises(ShapeError):
        BlockUnderTest("Compare", in_shapes=[(2,), (3,)])
    for bad in ({"op": "=>"}, {"op": "="}, {"constant": True}, {"constant": [1, 2]}, {"value": 1.0}):
        with pytest.raises(ValidationError):
            BlockUnderTest("Compare", bad)


# -- Logic ---------------------------------------------------------------------------------------------

A = [False, False, True, True]
B = [False, True, False, True]


@pytest.mark.parametrize("op, expected", [
    ("and", [False, False, False, True]),
    ("or", [False, True, True, True]),
    ("xor", [False, True, True, False]),
])
def test_logic_two_inputs_truth_table(op, expected):
    b = BlockUnderTest("Logic", op=op, in_shapes=[(4,), (4,)])
    assert port_names(b) == ["in1", "in2"]
    got = b.output(A, B)
    assert got.dtype == np.bool_
    np.testing.assert_array_equal(got, expected)


def test_logic_scalar():
    assert BlockUnderTest("Logic").output(True, True) == np.True_
    assert BlockUnderTest("Logic").output(True, False) == np.False_
    assert BlockUnderTest("Logic", op="or").output(False, False) == np.False_
    assert BlockUnderTest("Logic", op="xor").output(True, False) == np.True_


@pytest.mark.parametrize("op, expected", [
    # columns: (F,F,F) (T,F,F) (T,T,F) (T,T,T)
    ("and", [False, False, False, True]),
    ("or", [False, True, True, True]),
    ("xor", [False, True, False, True]),  # odd number true
])
def test_logic_three_inputs(op, expected):
    b = BlockUnderTest("Logic", op=op, n=3, in_shapes=[(4,)] * 3)
    assert port_names(b) == ["in1", "in2", "in3"]
    got = b.output([False, True, True, True], [False, False, True, True], [False, False, False, True])
    np.testing.assert_array_equal(got, expected)


def test_logic_not():
    b = BlockUnderTest("Logic", op="not")
    assert port_names(b) == ["in"]
    assert b.output(True) == np.False_
    assert b.output(False) == np.True_
    v = BlockUnderTest("Logic", op="not", in_shapes=[(3,)])
    np.testing.assert_array_equal(v.output([True, False, True]), [False, True, False])
    assert port_names(BlockUnderTest("Logic", op="not", n=1)) == ["in"]


def test_logic_n_from_expression_and_broadcast():
    b = BlockUnderTest("Logic", op="and", n="1 + 2", in_shapes=[(), (2,), ()])
    assert b.out_shapes == [(2,)]
    np.testing.assert_array_equal(b.output(True, [True, False], True), [True, False])
    np.testing.assert_array_equal(b.output(False, [True, True], True), [False, False])


def test_logic_batch():
    b = BlockUnderTest("Logic", [{"op": "or"}] * 3)
    got = b.output_batch(np.array([True, False, False]), np.array([False, True, False]))[0]
    np.testing.assert_array_equal(got, [True, True, False])
    BlockUnderTest.batch_invariant("Logic", [{"op": "xor", "n": 3}] * 3,
                                   inputs=[[True, True, True], [True, False, False], [False, False, False]])
    BlockUnderTest.batch_invariant("Logic", [{"op": "not"}] * 3,
                                   inputs=[[[True, False]], [[False, False]], [[True, True]]], in_shapes=[(2,)])


@pytest.mark.parametrize("params, message", [
    ({"op": "and", "n": 1}, "n >= 2"),
    ({"op": "or", "n": 0}, "at least 1"),
    ({"op": "not", "n": 3}, "exactly one input"),
    ({"op": "nand"}, "op"),
    ({"n": 2.5}, "n"),
    ({"inputs": 2}, "inputs"),
])
def test_logic_validation(params, message):
    with pytest.raises(ValidationError, match=message):
        BlockUnderTest("Logic", params)


def test_logic_shape_error():
    with pytest.raises(ShapeError):
        BlockUnderTest("Logic", in_shapes=[(2,), (3,)])


# -- Switch --------------------------------------------------------------------------------------------

def test_switch_scalar():
    b = BlockUnderTest("Switch")
    assert port_names(b) == ["on_true", "condition", "on_false"]
    assert b.output(1.0, True, 2.0) == 1.0
    assert b.output(1.0, False, 2.0) == 2.0
    assert b.output(1.0, False, 2.0).dtype == np.float64


def test_switch_vector_and_broadcast():
    b = BlockUnderTest("Switch", in_shapes=[(3,), (3,), (3,)])
    np.testing.assert_array_equal(b.output([1, 2, 3], [True, False, True], [10, 20, 30]), [1.0, 20.0, 3.0])
    b = BlockUnderTest("Switch", in_shapes=[(), (3,), ()])  # a vector condition picks per element
    assert b.out_shapes == [(3,)]
    np.testing.assert_array_equal(b.output(1.0, [False, True, False], -1.0), [-1.0, 1.0, -1.0])
    b = BlockUnderTest("Switch", in_shapes=[(2,), (), ()])  # a scalar condition picks the whole vector
    np.testing.assert_array_equal(b.output([1.0, 2.0], True, 5.0), [1.0, 2.0])
    np.testing.assert_array_equal(b.output([1.0, 2.0], False, 5.0), [5.0, 5.0])


def test_switch_batch():
    b = BlockUnderTest("Switch", [{}, {}, {}])
    got = b.output_batch(np.array([1.0, 2.0, 3.0]), np.array([True, False, True]),
                         np.array([-1.0, -2.0, -3.0]))[0]
    np.testing.assert_array_equal(got, [1.0, -2.0, 3.0])
    BlockUnderTest.batch_invariant("Switch", [{}, {}, {}],
                                   inputs=[[[1.0, 2.0], True, 0.0], [[3.0, 4.0], False, 9.0],
                                           [[5.0, 6.0], True, 1.0]],
                                   in_shapes=[(2,), (), ()])


def test_switch_errors():
    with pytest.raises(ShapeError):
        BlockUnderTest("Switch", in_shapes=[(2,), (), (3,)])
    with pytest.raises(ShapeError):
        BlockUnderTest("Switch", in_shapes=[(2,), (3,), (2,)])
    with pytest.raises(ValidationError):
        BlockUnderTest("Switch", {"threshold": 0.5})
