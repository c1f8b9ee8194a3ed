"""Arithmetic blocks against hand-computed values: scalar, vector, batched, validation, shapes."""
from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydantic import ValidationError

from blockrun.engine import ShapeError
from blockrun.engine.testing import BlockUnderTest as B


def names(b: B) -> list[str]:
    return [p.name for p in b.block.input_ports()]


# -- Sum -----------------------------------------------------------------------------------------

def test_sum_scalar():
    b = B("Sum", signs="+-")
    assert names(b) == ["in1", "in2"]
    assert b.out_shapes == [()]
    assert b.output(5.0, 3.0) == 2.0


def test_sum_default_adds_two():
    assert B("Sum").output(1.5, 2.25) == 3.75


def test_sum_vector_three_inputs():
    b = B("Sum", signs="++-", in_shapes=[(2,), (2,), (2,)])
    assert b.out_shapes == [(2,)]
    assert_array_equal(b.output([1, 2], [10, 20], [100, 200]), [-89.0, -178.0])


def test_sum_leading_minus():
    assert B("Sum", signs="-+").output(5.0, 3.0) == -2.0


def test_sum_scalar_broadcasts_against_vector():
    b = B("Sum", signs="+-", in_shapes=[(3,), ()])
    assert b.out_shapes == [(3,)]
    assert_array_equal(b.output([1, 2, 3], 1.0), [0.0, 1.0, 2.0])
    b = B("Sum", signs="-+", in_shapes=[(), (3,)])
    assert_array_equal(b.output(1.0, [1, 2, 3]), [0.0, 1.0, 2.0])


def test_sum_single_sign_sums_vector_elements():
    b = B("Sum", signs="+", in_shapes=[(3,)])
    assert b.out_shapes == [()]
    assert b.output([1.0, 2.0, 4.0]) == 7.0
    assert B("Sum", signs="-", in_shapes=[(3,)]).output([1.0, 2.0, 4.0]) == -7.0


def test_sum_single_sign_scalar_passes_through():
    assert B("Sum", signs="+").output(4.5) == 4.5
    assert B("Sum", signs="-").output(4.5) == -4.5


def test_sum_single_sign_shape_known_without_input():
    b = B("Sum", signs="+", in_shapes=[(3,)])
    assert b.block.infer_shapes([None]) == [()]


def test_sum_batched_scalar_against_vector_of_batch_length():
    # N == n = 3: a scalar input must broadcast along the elements, not the batch axis
    b = B("Sum", [{"signs": "+-"}] * 3, in_shapes=[(3,), ()])
    out = b.output_batch(np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9]]), np.array([1, 10, 100]))[0]
    assert_array_equal(out, [[0, 1, 2], [-6, -5, -4], [-93, -92, -91]])


def test_sum_batch_invariant():
    B.batch_invariant("Sum", [{"signs": "+-+"}] * 3,
                      inputs=[[[1, 2], 3.0, [0.5, 0.25]], [[4, 5], -1.0, [2, 2]], [[0, 0], 0.0, [7, -7]]],
                      in_shapes=[(2,), (), (2,)])
    B.batch_invariant("Sum", [{"signs": "-"}] * 3, inputs=[[[1, 2, 3]], [[4, 5, 6]], [[-1, 0, 1]]],
                      in_shapes=[(3,)])


@pytest.mark.parametrize("signs", ["", "+*", "+ -", "a", "++|"])
def test_sum_rejects_bad_signs(signs):
    with pytest.raises(ValidationError, match="signs"):
        B("Sum", signs=signs)


def test_sum_vector_lengths_differ():
    with pytest.raises(ShapeError) as exc:
        B("Sum", signs="++", in_shapes=[(2,), (3,)])
    assert exc.value.port == "in2"
    assert "vector of 3" in exc.value.message and "vector of 2" in exc.value.message


def test_sum_unknown_input_gives_unknown_output():
    b = B("Sum", signs="++", in_shapes=[(2,), (2,)])
    assert b.block.infer_shapes([(2,), None]) == [None]


# -- Gain ----------------------------------------------------------------------------------------

def test_gain_scalar_and_vector():
    assert B("Gain", gain=2.5).output(4.0) == 10.0
    assert_array_equal(B("Gain", gain=-2.0, in_shapes=[(3,)]).output([1, 2, 3]), [-2, -4, -6])
    assert_array_equal(B("Gain", gain=[1.0, 2.0, 3.0], in_shapes=[(3,)]).output([1, 1, 2]), [1, 2, 6])


def test_gain_vector_gain_scalar_input_batched():
    b = B("Gain", [{"gain": [1, 2, 3]}, {"gain": [4, 5, 6]}, {"gain": [7, 8, 9]}])
    assert b.out_shapes == [(3,)]
    out = b.output_batch(np.array([1.0, 10.0, 100.0]))[0]
    assert_array_equal(out, [[1, 2, 3], [40, 50, 60], [700, 800, 900]])


def test_gain_batch_invariant():
    B.batch_invariant("Gain", [{"gain": 1.0}, {"gain": -2.0}, {"gain": 0.5}],
                      inputs=[[[1, 2]], [[3, 4]], [[5, 6]]], in_shapes=[(2,)])


def test_gain_length_mismatch():
    with pytest.raises(ShapeError, match="gain"):
        B("Gain", gain=[1.0, 2.0], in_shapes=[(3,)])


# -- Product -------------------------------------------------------------------------------------

def test_product_scalar_ops():
    assert B("Product").output(3.0, 4.0) == 12.0
    assert B("Product", ops="*/").output(3.0, 4.0) == 0.75
    assert B("Product", ops="/*").output(4.0, 2.0) == 0.5
    assert B("Product", ops="//").output(2.0, 4.0) == 0.125
    assert B("Product", ops="**/").output(2.0, 3.0, 4.0) == 1.5


def test_product_vector_and_broadcast():
    b = B("Product", ops="*/", in_shapes=[(3,), (3,)])
    assert_array_equal(b.output([1, 4, 9], [2, 2, 3]), [0.5, 2.0, 3.0])
    b = B("Product", ops="/*", in_shapes=[(), (2,)])
    assert b.out_shapes == [(2,)]
    assert_array_equal(b.output(2.0, [1.0, 4.0]), [0.5, 2.0])


def test_product_single_op_collapses_vector():
    b = B("Product", ops="*", in_shapes=[(3,)])
    assert b.out_shapes == [()]
    assert b.output([2.0, 3.0, 4.0]) == 24.0
    assert B("Product", ops="/", in_shapes=[(3,)]).output([2.0, 2.0, 2.0]) == 0.125
    assert B("Product", ops="/").output(4.0) == 0.25
    assert B("Product", ops="*").output(4.0) == 4.0


def test_product_division_by_zero_is_inf_not_hidden():
    with np.errstate(divide="ignore", invalid="ignore"):
        assert B("Product", ops="*/").output(1.0, 0.0) == np.inf
        assert B("Product", ops="*/").output(-1.0, 0.0) == -np.inf
        assert np.isnan(B("Product", ops="*/").output(0.0, 0.0))
        assert B("Product", ops="/").output(0.0) == np.inf


def test_product_batched_scalar_against_vector_of_batch_length():
    b = B("Product", [{"ops": "*/"}] * 3, in_shapes=[(3,), ()])
    out = b.output_batch(np.array([[2, 4, 6]] * 3), np.array([1.0, 2.0, 4.0]))[0]
    assert_array_equal(out, [[2, 4, 6], [1, 2, 3], [0.5, 1, 1.5]])


def test_product_batch_invariant():
    B.batch_invariant("Product", [{"ops": "*/"}] * 3,
                      inputs=[[[1, 2], 4.0], [[3, 6], 3.0], [[-1, 1], 0.5]], in_shapes=[(2,), ()])


@pytest.mark.parametrize("ops", ["", "*+", "x", "* /"])
def test_product_rejects_bad_ops(ops):
    with pytest.raises(ValidationError, match="ops"):
        B("Product", ops=ops)


def test_product_vector_lengths_differ():
    with pytest.raises(ShapeError) as exc:
        B("Product", ops="**", in_shapes=[(4,), (2,)])
    assert exc.value.port == "in2"


# -- Abs, Sign, Sqrt, Power ----------------------------------------------------------------------

def test_abs():
    assert B("Abs").output(-2.5) == 2.5
    assert_array_equal(B("Abs", in_shapes=[(3,)]).output([-1, 0, 2]), [1, 0, 2])
    B.batch_invariant("Abs", [{}] * 3, inputs=[[[-1, 2]], [[3, -4]], [[0, -0.5]]], in_shapes=[(2,)])


def test_sign():
    assert B("Sign").output(-3.0) == -1.0
    assert B("Sign").output(0.0) == 0.0
    assert B("Sign").output(0.1) == 1.0
    assert_array_equal(B("Sign", in_shapes=[(4,)]).output([-2, 0, 5, -0.0]), [-1, 0, 1, 0])
    B.batch_invariant("Sign", [{}] * 3, inputs=[[-1.0], [0.0], [2.0]])


def test_sqrt():
    assert B("Sqrt").output(9.0) == 3.0
    assert_array_equal(B("Sqrt", in_shapes=[(3,)]).output([0, 4, 2.25]), [0, 2, 1.5])
    B.batch_invariant("Sqrt", [{}] * 3, inputs=[[[1, 4]], [[9, 16]], [[0, 0.25]]], in_shapes=[(2,)])


def test_sqrt_negative_is_nan_not_clipped():
    with np.errstate(invalid="ignore"):
        out = B("Sqrt", in_shapes=[(2,)]).output([-1.0, 4.0])
    assert np.isnan(out[0]) and out[1] == 2.0


def test_power():
    assert B("Power").output(3.0) == 9.0
    assert B("Power", exponent=-1.0).output(4.0) == 0.25
    assert_allclose(B("Power", exponent=0.5, in_shapes=[(2,)]).output([4.0, 9.0]), [2.0, 3.0])
    assert_array_equal(B("Power", exponent=3.0, in_shapes=[(3,)]).output([-2, 0, 1]), [-8, 0, 1])


def test_power_negative_base_fractional_exponent_is_nan():
    with np.errstate(invalid="ignore"):
        assert np.isnan(B("Power", exponent=0.5).output(-4.0))


def test_power_batched_exponents_on_vector():
    b = B("Power", [{"exponent": 1.0}, {"exponent": 2.0}, {"exponent": 3.0}], in_shapes=[(3,)])
    out = b.output_batch(np.array([[1, 2, 3]] * 3, dtype=float))[0]
    assert_array_equal(out, [[1, 2, 3], [1, 4, 9], [1, 8, 27]])
    B.batch_invariant("Power", [{"exponent": 1.0}, {"exponent": 2.0}, {"exponent": 0.5}],
                      inputs=[[[1, 2]], [[3, 4]], [[9, 16]]], in_shapes=[(2,)])


def test_power_rejects_non_number():
    with pytest.raises(ValidationError):
        B("Power", exponent=True)


# -- MinMax --------------------------------------------------------------------------------------

def test_minmax_scalars():
    b = B("MinMax")
    assert names(b) == ["in1", "in2"]
    assert b.output(3.0, -1.0) == -1.0
    assert B("MinMax", function="max").output(3.0, -1.0) == 3.0


def test_minmax_vectors_elementwise_three_inputs():
    b = B("MinMax", function="max", n=3, in_shapes=[(3,), (3,), (3,)])
    assert names(b) == ["in1", "in2", "in3"]
    assert_array_equal(b.output([1, 5, 0], [4, 2, 0], [2, 3, 7]), [4, 5, 7])
    b = B("MinMax", function="min", n=3, in_shapes=[(3,), (3,), (3,)])
    assert_array_equal(b.output([1, 5, 0], [4, 2, 0], [2, 3, -7]), [1, 2, -7])


def test_minmax_scalar_broadcast():
    b = B("MinMax", function="min", in_shapes=[(3,), ()])
    assert b.out_shapes == [(3,)]
    assert_array_equal(b.output([1, 5, 3], 2.0), [1, 2, 2])


def test_minmax_single_input_reduces_elements():
    b = B("MinMax", function="min", n=1, in_shapes=[(4,)])
    assert names(b) == ["in"]
    assert b.out_shapes == [()]
    assert b.output([3.0, -2.0, 5.0, 0.0]) == -2.0
    assert B("MinMax", function="max", n=1, in_shapes=[(4,)]).output([3.0, -2.0, 5.0, 0.0]) == 5.0
    assert B("MinMax", function="max", n=1).output(1.5) == 1.5


def test_minmax_nan_propagates():
    assert np.isnan(B("MinMax").output(np.nan, 1.0))
    assert np.isnan(B("MinMax", function="max", n=1, in_shapes=[(2,)]).output([np.nan, 1.0]))


def test_minmax_batch_invariant():
    B.batch_invariant("MinMax", [{"function": "max", "n": 2}] * 3,
                      inputs=[[[1, 4], 2.0], [[5, 0], 3.0], [[-1, -2], -3.0]], in_shapes=[(2,), ()])
    B.batch_invariant("MinMax", [{"function": "min", "n": 1}] * 3,
                      inputs=[[[1, 4, 2]], [[5, 0, 3]], [[-1, -2, -3]]], in_shapes=[(3,)])


@pytest.mark.parametrize("kw", [{"n": 0}, {"n": -2}, {"function": "avg"}])
def test_minmax_rejects_bad_params(kw):
    with pytest.raises(ValidationError):
        B("MinMax", **kw)


def test_minmax_vector_lengths_differ():
    with pytest.raises(ShapeError) as exc:
        B("MinMax", n=3, in_shapes=[(2,), (), (3,)])
    assert exc.value.port == "in3"


# -- Saturation ----------------------------------------------------------------------------------

def test_saturation_scalar():
    b = B("Saturation", lower=-1.0, upper=2.0)
    assert b.output(0.5) == 0.5
    assert b.output(3.0) == 2.0
    assert b.output(-5.0) == -1.0


def test_saturation_vector_limits():
    b = B("Saturation", lower=[0, -1, -2], upper=[1, 1, 2], in_shapes=[(3,)])
    assert_array_equal(b.output([5, 0.5, -3]), [1, 0.5, -2])
    b = B("Saturation", lower=[0, -1, -2], upper=[1, 1, 2])  # scalar input, vector limits
    assert b.out_shapes == [(3,)]
    assert_array_equal(b.output(1.5), [1, 1, 1.5])


def test_saturation_nan_passes():
    assert np.isnan(B("Saturation").output(np.nan))


def test_saturation_batched():
    b = B("Saturation", [{"lower": 0, "upper": 1}, {"lower": -2, "upper": 2}, {"lower": 5, "upper": 5}],
          in_shapes=[(3,)])
    out = b.output_batch(np.array([[-1, 0.5, 3]] * 3, dtype=float))[0]
    assert_array_equal(out, [[0, 0.5, 1], [-1, 0.5, 2], [5, 5, 5]])
    B.batch_invariant("Saturation", [{"lower": [0, 0], "upper": 1}, {"lower": [-2, 0], "upper": 2},
                                     {"lower": [-1, 1], "upper": 3}],
                      inputs=[[[-1, 2]], [[-3, 1]], [[0.5, 4]]], in_shapes=[(2,)])


@pytest.mark.parametrize("kw", [{"lower": 1.0, "upper": 0.0}, {"lower": [0, 2], "upper": [1, 1]},
                                {"lower": [0, 0], "upper": [1, 1, 1]}, {"lower": [[0.0]], "upper": 1.0}])
def test_saturation_rejects_bad_limits(kw):
    with pytest.raises(ValidationError, match="lower|upper"):
        B("Saturation", **kw)


def test_saturation_limit_length_differs_from_input():
    with pytest.raises(ShapeError) as exc:
        B("Saturation", lower=[0, 0], upper=1.0, in_shapes=[(3,)])
    assert exc.value.port == "in" and "lower" in exc.value.message


# -- DeadZone ------------------------------------------------------------------------------------

def test_deadzone_scalar():
    b = B("DeadZone")
    assert b.output(0.2) == 0.0
    assert b.output(0.5) == 0.0
    assert b.output(-0.5) == 0.0
    assert b.output(2.0) == 1.5
    assert b.output(-2.0) == -1.5


def test_deadzone_vector_and_asymmetric():
    b = B("DeadZone", lower=-1.0, upper=2.0, in_shapes=[(4,)])
    assert_array_equal(b.output([-3, 0, 1.5, 5]), [-2, 0, 0, 3])
    b = B("DeadZone", lower=[0, -1], upper=[1, 0], in_shapes=[(2,)])
    assert_array_equal(b.output([3, -4]), [2, -3])


def test_deadzone_nan_is_not_zeroed():
    assert np.isnan(B("DeadZone").output(np.nan))


def test_deadzone_batched():
    b = B("DeadZone", [{"lower": 0, "upper": 1}, {"lower": -2, "upper": 2}, {"lower": 0, "upper": 0}],
          in_shapes=[(3,)])
    out = b.output_batch(np.array([[-1, 0.5, 3]] * 3, dtype=float))[0]
    assert_array_equal(out, [[-1, 0, 2], [0, 0, 1], [-1, 0.5, 3]])
    B.batch_invariant("DeadZone", [{"lower": -1, "upper": 1}, {"lower": 0, "upper": 3},
                                   {"lower": -0.5, "upper": 0.5}],
                      inputs=[[[-2, 2]], [[-1, 4]], [[0.25, 1]]], in_shapes=[(2,)])


def test_deadzone_rejects_lower_above_upper():
    with pytest.raises(ValidationError, match="lower <= upper"):
        B("DeadZone", lower=1.0, upper=-1.0)


# -- Bias ----------------------------------------------------------------------------------------

def test_bias():
    assert B("Bias", bias=1.5).output(2.0) == 3.5
    assert B("Bias").output(2.0) == 2.0
    assert_array_equal(B("Bias", bias=[1, -1], in_shapes=[(2,)]).output([10, 10]), [11, 9])
    assert_array_equal(B("Bias", bias=-1.0, in_shapes=[(2,)]).output([10, 20]), [9, 19])


def test_bias_batched_vector_bias_scalar_input():
    b = B("Bias", [{"bias": [1, 2, 3]}, {"bias": [0, 0, 0]}, {"bias": [-1, -2, -3]}])
    out = b.output_batch(np.array([10.0, 20.0, 30.0]))[0]
    assert_array_equal(out, [[11, 12, 13], [20, 20, 20], [29, 28, 27]])
    B.batch_invariant("Bias", [{"bias": [1, 1]}, {"bias": [2, 3]}, {"bias": [-0.5, 0]}],
                      inputs=[[[1, 2]], [[3, 4]], [[5, 6]]], in_shapes=[(2,)])


def test_bias_errors():
    with pytest.raises(ValidationError, match="bias"):
        B("Bias", bias=[[1.0, 2.0]])
    with pytest.raises(ShapeError):
        B("Bias", bias=[1.0, 2.0], in_shapes=[(3,)])


# -- all ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind,kw,shape", [
    ("Sum", {"signs": "+"}, ()), ("Sum", {"signs": "+"}, (2,)), ("Product", {"ops": "*"}, ()),
    ("Gain", {}, (2,)), ("Abs", {}, (2,)), ("Sign", {}, ()), ("Sqrt", {}, (2,)), ("Power", {"exponent": 1.0}, ()),
    ("MinMax", {"n": 1}, ()), ("Saturation", {"lower": -10, "upper": 10}, (2,)),
    ("DeadZone", {"lower": 0, "upper": 0}, (2,)), ("Bias", {}, ()),
])
def test_outputs_are_fresh_float_arrays(kind, kw, shape):
    b = B(kind, kw, in_shapes=[shape])
    u = np.ones((1, *shape))
    out = b.block.output(0.0, (u,), None, None, b.p)
    assert out.dtype == np.float64
    assert not np.shares_memory(out, u)
    assert_array_equal(u, 1.0)


def test_family():
    for kind in ("Sum", "Gain", "Product", "Abs", "Sign", "Sqrt", "Power", "MinMax", "Saturation",
                 "DeadZone", "Bias"):
        assert B(kind, {"n": 2} if kind == "MinMax" else {}).cls.family == "arithmetic"


# -- Norm ------------------------------------------------------------------------------------------

def test_norm_of_vector_scalar_and_batch():
    b = B("Norm", in_shapes=[(3,)])
    assert b.out_shapes == [()]
    assert b.output([3.0, 4.0, 12.0]) == 13.0
    assert B("Norm").output(-2.5) == 2.5
    B.batch_invariant("Norm", [{}, {}, {}], inputs=[[[1.0, 0.0]], [[0.6, 0.8]], [[-5.0, 12.0]]],
                                   in_shapes=[(2,)])
