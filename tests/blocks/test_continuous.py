"""Continuous blocks against hand-computed values: Integrator, Derivative, FirstOrderLag,
TransferFunction, StateSpace."""
from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from blockrun.blocks.continuous import Derivative, FirstOrderLag, Integrator, StateSpace, TransferFunction
from blockrun.engine import ShapeError
from blockrun.engine.testing import BlockUnderTest

S_VALUES = [1j, 0.5 + 2j, -3 + 0.1j, 2.0, -0.7 - 5j]


def probe_matrices(b: BlockUnderTest, i: int = 0):
    """(A, B, C, D) of instance i, read back by probing derivative/output with unit vectors."""
    n = b.state_shape[0]
    in_shape, out_shape = b.in_shapes[0], b.out_shapes[0]
    m = in_shape[0] if in_shape else 1
    q = out_shape[0] if out_shape else 1
    zero_u = np.zeros(in_shape)
    a, bm = np.zeros((n, n)), np.zeros((n, m))
    c, d = np.zeros((q, n)), np.zeros((q, m))
    for j in range(n):
        e = np.eye(n)[j]
        a[:, j] = b.derivative_batch(zero_u, x=e)[i]
        c[:, j] = np.reshape(b.output_batch(zero_u, x=e)[0][i], q)
    for j in range(m):
        e = np.eye(m)[j].reshape(in_shape) if in_shape else np.float64(1.0)
        bm[:, j] = b.derivative_batch(e, x=np.zeros(n))[i]
        d[:, j] = np.reshape(b.output_batch(e, x=np.zeros(n))[0][i], q)
    return a, bm, c, d


def frequency_response(a, b, c, d, s):
    return c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b) + d


# -- Integrator -----------------------------------------------------------------------------------


def test_integrator_scalar():
    b = BlockUnderTest(Integrator, initial=1.5)
    assert b.initial_state() == 1.5
    assert b.output(7.0, x=2.5) == 2.5
    assert b.derivative(3.0, x=2.5) == 3.0
    assert b.block.input_ports()[0].feedthrough is False


def test_integrator_vector_input_and_vector_initial():
    b = BlockUnderTest(Integrator, in_shapes=[(3,)])
    assert b.state_shape == (3,)
    np.testing.assert_array_equal(b.initial_state(), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(b.derivative([1.0, -2.0, 3.0]), [1.0, -2.0, 3.0])
    np.testing.assert_array_equal(b.output([9.0, 9.0, 9.0], x=[4.0, 5.0, 6.0]), [4.0, 5.0, 6.0])

    b = BlockUnderTest(Integrator, initial=[1.0, 2.0])  # scalar input spreads over the state
    assert b.out_shapes == [(2,)]
    np.testing.assert_array_equal(b.initial_state(), [1.0, 2.0])
    np.testing.assert_array_equal(b.derivative(4.0), [4.0, 4.0])


def test_integrator_fallback_shapes():
    assert BlockUnderTest(Integrator, initial=[1.0, 2.0, 3.0]).block.fallback_shapes() == [(3,)]
    assert BlockUnderTest(Integrator).block.fallback_shapes() == [()]


def test_integrator_shape_mismatch():
    with pytest.raises(ShapeError):
        BlockUnderTest(Integrator, initial=[1.0, 2.0], in_shapes=[(3,)])


def test_integrator_limits_stop_and_clip():
    b = BlockUnderTest(Integrator, lower=-1.0, upper=1.0, in_shapes=[(5,)])
    assert type(b.block).has_project is True and b.block.has_project is True
    x = [1.0, 1.0, -1.0, -1.0, 0.5]
    u = [2.0, -2.0, -2.0, 3.0, 2.0]
    # blocked at the upper limit going up and at the lower limit going down
    np.testing.assert_array_equal(b.derivative(u, x=x), [0.0, -2.0, 0.0, 3.0, 2.0])
    np.testing.assert_array_equal(b.block.project(np.array([[-3.0, 0.2, 5.0, 1.0, -1.0]]), b.p),
                                  [[-1.0, 0.2, 1.0, 1.0, -1.0]])
    np.testing.assert_array_equal(b.output(u, x=[1.5, -4.0, 0.0, 0.9, -1.0]), [1.0, -1.0, 0.0, 0.9, -1.0])


def test_integrator_one_sided_limit():
    b = BlockUnderTest(Integrator, upper=2.0)
    assert b.derivative(1.0, x=2.0) == 0.0
    assert b.derivative(1.0, x=-1e9) == 1.0
    assert b.output(0.0, x=3.0) == 2.0
    assert b.block.project(np.array([-50.0, 3.0]), b.p).tolist() == [-50.0, 2.0]


def test_integrator_without_limits_projects_nothing():
    b = BlockUnderTest(Integrator)
    assert b.block.has_project is False
    assert b.block.project(np.array([1e300]), b.p)[0] == 1e300


def test_integrator_batch():
    BlockUnderTest.batch_invariant(Integrator, [{"initial": 0.0}, {"initial": 1.0}, {"initial": -2.0}],
                                   inputs=[[1.0], [2.0], [3.0]])
    BlockUnderTest.batch_invariant(Integrator, [{"initial": [0.0, 1.0]}, {"initial": [1.0, 2.0]},
                                                {"initial": [-2.0, 0.5]}],
                                   inputs=[[1.0], [2.0], [3.0]], x=[[0.0, 1.0], [2.0, 2.0], [5.0, 6.0]])
    b = BlockUnderTest(Integrator, [{"initial": 0.0}, {"initial": 1.0}, {"initial": -2.0}])
    np.testing.assert_array_equal(b.initial_state_batch(), [0.0, 1.0, -2.0])


def test_integrator_validation():
    with pytest.raises(ValidationError, match="lower"):
        Integrator.Params(lower=1.0, upper=0.0)
    with pytest.raises(ValidationError, match="inside"):
        Integrator.Params(initial=2.0, lower=-1.0, upper=1.0)
    with pytest.raises(ValidationError, match="inside"):
        Integrator.Params(initial=[0.0, -3.0], lower=-1.0)
    with pytest.raises(ValidationError, match="matrix"):
        Integrator.Params(initial=[[1.0, 2.0], [3.0, 4.0]])
    with pytest.raises(ValidationError):
        Integrator.Params(gain=2.0)  # unknown param
    assert Integrator.Params(initial=1.0, lower=1.0, upper=1.0).initial == 1.0


# -- Derivative -----------------------------------------------------------------------------------


def test_derivative_first_step_is_zero():
    b = BlockUnderTest(Derivative)
    assert b.dstate_shape == (2,)
    xd0 = b.initial_dstate()
    assert xd0[0] == 0.0 and np.isnan(xd0[1])
    assert b.output(5.0, t=0.0) == 0.0
    assert b.block.input_ports()[0].feedthrough is True
    assert b.block.sample_time() is None


def test_derivative_scalar_difference_and_update():
    b = BlockUnderTest(Derivative)
    assert b.output(1.5, t=0.2, xd=[1.0, 0.1]) == pytest.approx(5.0)   # (1.5 - 1) / 0.1
    assert b.output(1.5, t=0.1, xd=[1.0, 0.1]) == 0.0                   # no time has passed
    np.testing.assert_array_equal(b.update(2.0, t=0.3, xd=[1.0, 0.1]), [2.0, 0.3])


def test_derivative_vector():
    b = BlockUnderTest(Derivative, in_shapes=[(3,)])
    assert b.dstate_shape == (4,)
    np.testing.assert_allclose(b.output([2.0, 2.0, 2.0], t=0.5, xd=[1.0, 2.0, 3.0, 0.0]), [2.0, 0.0, -2.0])
    np.testing.assert_array_equal(b.output([2.0, 2.0, 2.0], t=0.5), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(b.update([4.0, 5.0, 6.0], t=0.25), [4.0, 5.0, 6.0, 0.25])


def test_derivative_batch():
    BlockUnderTest.batch_invariant(Derivative, [{}, {}, {}], inputs=[[1.0], [2.0], [-3.0]], t=1.0,
                                   xd=[[0.0, np.nan], [1.0, 0.5], [2.0, 0.9]])
    b = BlockUnderTest(Derivative, [{}, {}, {}])
    out = b.output_batch(np.array([1.0, 2.0, -3.0]), t=1.0, xd=np.array([[0.0, np.nan], [1.0, 0.5], [2.0, 0.9]]))
    np.testing.assert_allclose(out[0], [0.0, 2.0, -50.0])


# -- FirstOrderLag --------------------------------------------------------------------------------


def test_lag_scalar():
    b = BlockUnderTest(FirstOrderLag, time_constant=2.0, gain=3.0, initial=0.25)
    assert b.initial_state() == 0.25
    assert b.derivative(1.0, x=0.5) == pytest.approx(1.25)   # (3*1 - 0.5) / 2
    assert b.output(100.0, x=0.5) == 0.5
    assert b.block.input_ports()[0].feedthrough is False


def test_lag_vector():
    b = BlockUnderTest(FirstOrderLag, time_constant=0.5, gain=[1.0, 2.0])
    assert b.out_shapes == [(2,)] and b.block.fallback_shapes() == [(2,)]
    np.testing.assert_allclose(b.derivative(2.0, x=[0.0, 1.0]), [4.0, 6.0])   # [(2-0)/.5, (4-1)/.5]
    b = BlockUnderTest(FirstOrderLag, in_shapes=[(3,)])
    np.testing.assert_allclose(b.derivative([1.0, 2.0, 3.0], x=[1.0, 0.0, 4.0]), [0.0, 2.0, -1.0])


def test_lag_batch():
    BlockUnderTest.batch_invariant(FirstOrderLag, [{"time_constant": 1.0}, {"time_constant": 2.0, "gain": 3.0},
                                                   {"time_constant": 0.1, "initial": 1.0}],
                                   inputs=[[1.0], [2.0], [3.0]], x=[0.0, 1.0, 2.0])
    b = BlockUnderTest(FirstOrderLag, [{"time_constant": 1.0}, {"time_constant": 2.0, "gain": 3.0},
                                       {"time_constant": 0.1}])
    np.testing.assert_allclose(b.derivative_batch(np.array([1.0, 2.0, 3.0]), x=np.array([0.0, 1.0, 2.0])),
                               [1.0, 2.5, 10.0])


def test_lag_validation_and_shapes():
    for tau in (0.0, -1.0):
        with pytest.raises(ValidationError, match="time_constant"):
            FirstOrderLag.Params(time_constant=tau)
    with pytest.raises(ShapeError):
        BlockUnderTest(FirstOrderLag, gain=[1.0, 2.0], in_shapes=[(3,)])


# -- TransferFunction -----------------------------------------------------------------------------


def test_tf_first_order_hand_values():
    b = BlockUnderTest(TransferFunction, num=[1.0], den=[1.0, 2.0])   # 1 / (s + 2)
    assert b.state_shape == (1,)
    assert b.derivative(3.0, x=[0.5]).tolist() == [2.0]   # -2*0.5 + 3
    assert b.output(3.0, x=[0.5]) == 0.5
    assert b.block.input_ports()[0].feedthrough is False


def test_tf_second_order_hand_values():
    b = BlockUnderTest(TransferFunction, num=[2.0, 1.0], den=[1.0, 3.0, 2.0])
    # A = [[-3, -2], [1, 0]], B = [1, 0], C = [2, 1], D = 0
    np.testing.assert_array_equal(b.derivative(1.0, x=[1.0, 2.0]), [-6.0, 1.0])
    assert b.output(1.0, x=[1.0, 2.0]) == 4.0
    np.testing.assert_array_equal(b.initial_state(), [0.0, 0.0])
    b = BlockUnderTest(TransferFunction, num=[2.0, 1.0], den=[1.0, 3.0, 2.0], initial=[1.0, -1.0])
    np.testing.assert_array_equal(b.initial_state(), [1.0, -1.0])


def test_tf_feedthrough_normalized_by_den0():
    b = BlockUnderTest(TransferFunction, num=[1.0, 1.0], den=[2.0, 4.0])   # 0.5 (s+1)/(s+2)
    assert b.block.input_ports()[0].feedthrough is True
    assert b.output(2.0, x=[1.0]) == pytest.approx(0.5)    # C = -0.5, D = 0.5
    assert b.derivative(2.0, x=[1.0]).tolist() == [0.0]    # -2*1 + 2
    zero_lead = BlockUnderTest(TransferFunction, num=[0.0, 1.0], den=[1.0, 1.0])
    assert zero_lead.block.input_ports()[0].feedthrough is False


@pytest.mark.parametrize("num, den", [
    ([1.0], [1.0, 2.0]),
    ([2.0, 1.0], [1.0, 3.0, 2.0]),
    ([3.0, 0.0, 1.0], [2.0, 1.0, 5.0, 4.0]),
    ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]),       # biproper: D != 0
    ([-1.0, 0.5, 0.0, 2.0], [1.0, 0.2, 3.0, 1.0]),
])
def test_tf_realization_matches_num_over_den(num, den):
    b = BlockUnderTest(TransferFunction, num=num, den=den)
    a, bm, c, d = probe_matrices(b)
    bound = (b.p.A[0], b.p.B[0][:, None], b.p.C[0][None, :], np.array([[b.p.D[0]]]))
    for s in S_VALUES:
        want = np.polyval(num, s) / np.polyval(den, s)
        assert frequency_response(a, bm, c, d, s)[0, 0] == pytest.approx(want, rel=1e-12)
        assert frequency_response(*bound, s)[0, 0] == pytest.approx(want, rel=1e-12)
    assert frequency_response(a, bm, c, d, 0.0)[0, 0] == pytest.approx(num[-1] / den[-1])   # DC gain


def test_tf_batched_coefficients():
    params = [{"num": [2.0, 1.0], "den": [1.0, 3.0, 2.0]},
              {"num": [0.0, 4.0], "den": [2.0, 2.0, 8.0]},
              {"num": [1.0, -1.0], "den": [1.0, 0.5, 0.25]}]
    b = BlockUnderTest(TransferFunction, params)
    assert b.p.A.shape == (3, 2, 2) and b.p.B.shape == (3, 2) and b.p.C.shape == (3, 2) and b.p.D.shape == (3,)
    np.testing.assert_allclose(b.p.A[1], [[-1.0, -4.0], [1.0, 0.0]])
    np.testing.assert_allclose(b.p.C[1], [0.0, 2.0])
    for i, prm in enumerate(params):
        a, bm, c, d = probe_matrices(b, i)
        for s in S_VALUES:
            want = np.polyval(prm["num"], s) / np.polyval(prm["den"], s)
            assert frequency_response(a, bm, c, d, s)[0, 0] == pytest.approx(want, rel=1e-12)
    BlockUnderTest.batch_invariant(TransferFunction, params, inputs=[[1.0], [2.0], [3.0]],
                                   x=[[1.0, 2.0], [0.5, -1.0], [3.0, 0.0]])


def test_tf_batch_must_agree_on_feedthrough():
    with pytest.raises(ValueError, match="feedthrough"):
        BlockUnderTest(TransferFunction, [{"num": [0.0, 1.0], "den": [1.0, 1.0]},
                                          {"num": [1.0, 1.0], "den": [1.0, 1.0]}])


def test_tf_validation():
    with pytest.raises(ValidationError, match="Gain"):
        TransferFunction.Params(num=[2.0], den=[3.0])
    with pytest.raises(ValidationError, match="nonzero"):
        TransferFunction.Params(num=[1.0], den=[0.0, 1.0])
    with pytest.raises(ValidationError, match="proper"):
        TransferFunction.Params(num=[1.0, 0.0, 0.0], den=[1.0, 1.0])
    with pytest.raises(ValidationError, match="initial"):
        TransferFunction.Params(num=[1.0], den=[1.0, 1.0], initial=[0.0, 0.0])
    with pytest.raises(ValidationError, match="num"):
        TransferFunction.Params(num=[], den=[1.0, 1.0])
    with pytest.raises(ValidationError):
        TransferFunction.Params(den=[1.0, 1.0])   # num is required


def test_tf_scalar_only():
    with pytest.raises(ShapeError) as err:
        BlockUnderTest(TransferFunction, num=[1.0], den=[1.0, 1.0], in_shapes=[(2,)])
    assert err.value.port == "in"
    assert BlockUnderTest(TransferFunction, num=[1.0], den=[1.0, 1.0]).block.fallback_shapes() == [()]


# -- StateSpace -----------------------------------------------------------------------------------

SISO = {"A": [[0.0, 1.0], [-2.0, -3.0]], "B": [[0.0], [1.0]], "C": [[1.0, 0.0]]}   # 1/(s^2 + 3s + 2)
MIMO = {"A": [[-1.0, 0.0], [0.0, -2.0]], "B": [[1.0, 2.0], [3.0, 4.0]],
        "C": [[1.0, 1.0], [1.0, -1.0], [0.0, 2.0]], "D": [[0.0, 1.0], [0.0, 0.0], [1.0, 0.0]]}


def test_ss_siso_hand_values():
    b = BlockUnderTest(StateSpace, SISO)
    assert b.in_shapes == [()] and b.out_shapes == [()] and b.state_shape == (2,)
    assert b.block.input_ports()[0].feedthrough is False
    np.testing.assert_array_equal(b.derivative(4.0, x=[1.0, 2.0]), [2.0, -4.0])
    assert b.output(4.0, x=[1.0, 2.0]) == 1.0
    np.testing.assert_array_equal(b.initial_state(), [0.0, 0.0])


def test_ss_mimo_hand_values():
    b = BlockUnderTest(StateSpace, MIMO, in_shapes=[(2,)], initial=[1.0, -1.0])
    assert b.out_shapes == [(3,)] and b.block.fallback_shapes() == [(3,)]
    assert b.block.input_ports()[0].feedthrough is True
    np.testing.assert_array_equal(b.derivative([1.0, -1.0], x=[1.0, 2.0]), [-2.0, -5.0])
    np.testing.assert_array_equal(b.output([1.0, -1.0], x=[1.0, 2.0]), [2.0, -1.0, 5.0])
    np.testing.assert_array_equal(b.initial_state(), [1.0, -1.0])


def test_ss_zero_d_is_not_feedthrough():
    b = BlockUnderTest(StateSpace, SISO, D=[[0.0]])
    assert b.block.input_ports()[0].feedthrough is False


@pytest.mark.parametrize("d", [None, [[0.5]]])
def test_ss_realization_matches_transfer_function(d):
    b = BlockUnderTest(StateSpace, SISO, D=d)
    a, bm, c, dm = probe_matrices(b)
    np.testing.assert_array_equal(a, SISO["A"])
    d0 = 0.0 if d is None else d[0][0]
    for s in S_VALUES + [0.0]:
        want = np.polyval([1.0], s) / np.polyval([1.0, 3.0, 2.0], s) + d0
        assert frequency_response(a, bm, c, dm, s)[0, 0] == pytest.approx(want, rel=1e-12)
    assert frequency_response(a, bm, c, dm, 0.0)[0, 0] == pytest.approx(0.5 + d0)   # DC gain


def test_ss_batched_matrices():
    params = [dict(SISO), dict(SISO, A=[[0.0, 1.0], [-5.0, -1.0]]), dict(SISO, C=[[2.0, 1.0]])]
    b = BlockUnderTest(StateSpace, params)
    assert b.p.A.shape == (3, 2, 2) and b.p.B.shape == (3, 2, 1) and b.p.C.shape == (3, 1, 2)
    out = b.output_batch(np.array([0.0, 0.0, 0.0]), x=np.array([[1.0, 2.0]] * 3))[0]
    np.testing.assert_array_equal(out, [1.0, 1.0, 4.0])
    der = b.derivative_batch(np.array([1.0, 1.0, 1.0]), x=np.array([[1.0, 2.0]] * 3))
    np.testing.assert_array_equal(der, [[2.0, -7.0], [2.0, -6.0], [2.0, -7.0]])
    BlockUnderTest.batch_invariant(StateSpace, params, inputs=[[1.0], [2.0], [3.0]],
                                   x=[[1.0, 2.0], [0.5, -1.0], [3.0, 0.0]])
    mimo = [dict(MIMO), dict(MIMO, B=[[0.0, 1.0], [1.0, 0.0]]), dict(MIMO, A=[[0.0, 1.0], [-1.0, 0.0]])]
    BlockUnderTest.batch_invariant(StateSpace, mimo, inputs=[[[1.0, 2.0]], [[0.0, -1.0]], [[3.0, 3.0]]],
                                   in_shapes=[(2,)], x=[[1.0, 2.0], [0.5, -1.0], [3.0, 0.0]])


def test_ss_input_shape_errors():
    with pytest.raises(ShapeError) as err:
        BlockUnderTest(StateSpace, MIMO, in_shapes=[()])
    assert err.value.port == "in"
    with pytest.raises(ShapeError):
        BlockUnderTest(StateSpace, SISO, in_shapes=[(2,)])


@pytest.mark.parametrize("change, message", [
    ({"A": [[1.0, 2.0]]}, "A must be square"),
    ({"A": [[1.0, 2.0], [3.0]]}, "A has rows of different lengths"),
    ({"A": []}, "A must be a non-empty"),
    ({"B": [[1.0], [2.0], [3.0]]}, r"B must be n x m with n = 2"),
    ({"C": [[1.0, 0.0, 0.0]]}, r"C must be p x n with n = 2"),
    ({"D": [[1.0, 0.0]]}, r"D must be p x m = 1 x 1"),
    ({"initial": [1.0]}, "initial must have n = 2"),
])
def test_ss_validation(change, message):
    with pytest.raises(ValidationError, match=message):
        StateSpace.Params(**dict(SISO, **change))
