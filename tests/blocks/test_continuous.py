"""Continuous blocks against hand-computed values: Integrator, Derivative, FirstOrderLag,
TransferFunction, StateSpace."""
from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import signal

from blockrun.blocks.continuous import Derivative, FirstOrderLag, Integrator, StateSpace, TransferFunction
from blockrun.engine import ShapeError, compile, load_text
from blockrun.engine.backends.fused import FusedSimulation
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
    assert b.block.has_project is True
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


def test_only_limited_integrators_are_projected_after_a_step():
    # has_project belongs to the instance: one Integrator type, limited or not, decides per block
    plan = compile(load_text(textwrap.dedent("""
        blockrun: 1
        simulation: {dt: 0.1}
        blocks:
          one:  {type: Constant, value: 1.0}
          free: {type: Integrator, inputs: [one]}
          held: {type: Integrator, upper: 0.25, inputs: [one]}
          lag:  {type: FirstOrderLag, inputs: [one]}
        """), "<test>"))
    assert [nd.path for nd in plan.projecting] == ["held"]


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
    np.testing.assert_array_equal(b.initial_dstate(), [0.0, 0.0])  # no sample stored yet
    assert b.output(5.0, t=0.0) == 0.0
    assert b.block.input_ports()[0].feedthrough is True
    assert b.block.sample_time() is None
    assert b.block.holds_within_step is True  # one value per step, held over the solver's stages


def test_derivative_scalar_difference_and_update():
    b = BlockUnderTest(Derivative, dt=0.1)
    assert b.output(1.5, t=0.2, xd=[1.0, 1.0]) == (1.5 - 1.0) / 0.1
    # divided by the step dt, never by the time since a sample: the value at t says nothing of t
    assert b.output(1.5, t=1e6, xd=[1.0, 1.0]) == (1.5 - 1.0) / 0.1
    np.testing.assert_array_equal(b.update(2.0, t=0.3, xd=[1.0, 1.0]), [2.0, 1.0])
    np.testing.assert_array_equal(b.update(-4.0, t=0.0), [-4.0, 1.0])


def test_derivative_vector():
    b = BlockUnderTest(Derivative, in_shapes=[(3,)], dt=0.5)
    assert b.dstate_shape == (4,) and b.out_shapes == [(3,)]
    np.testing.assert_array_equal(b.output([2.0, 2.0, 2.0], t=0.5, xd=[1.0, 2.0, 3.0, 1.0]), [2.0, 0.0, -2.0])
    np.testing.assert_array_equal(b.output([2.0, 2.0, 2.0], t=0.5), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(b.update([4.0, 5.0, 6.0], t=0.25), [4.0, 5.0, 6.0, 1.0])


def test_derivative_batch():
    BlockUnderTest.batch_invariant(Derivative, [{}, {}, {}], inputs=[[1.0], [2.0], [-3.0]], t=1.0,
                                   xd=[[0.0, 0.0], [1.0, 1.0], [2.0, 1.0]])
    BlockUnderTest.batch_invariant(Derivative, [{}, {}, {}], in_shapes=[(2,)], t=1.0,
                                   inputs=[[[1.0, 2.0]], [[2.0, 0.0]], [[-3.0, 1.0]]],
                                   xd=[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, -1.0, 1.0]])
    b = BlockUnderTest(Derivative, [{}, {}, {}], dt=0.1)
    out = b.output_batch(np.array([1.0, 2.0, -3.0]), t=1.0, xd=np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 1.0]]))
    np.testing.assert_array_equal(out[0], [0.0, (2.0 - 1.0) / 0.1, (-3.0 - 2.0) / 0.1])


# The Derivative in diagrams: the kick it passes on, its accuracy, against an ideal PID's transfer
# function. Diagrams are JSON (flow-style YAML); the fused backend runs the long ones (it gives the
# interpreter's numbers bit for bit: tests/engine/test_fused_library_b.py).

SOLVERS = ("euler", "heun", "rk4")


def _run(blocks: dict, record: dict, solver: str, dt: float, t_end: float, batch=None):
    text = json.dumps({"blockrun": 1, "name": "derivative", "blocks": blocks, "record": record,
                       "simulation": {"t_end": t_end, "dt": dt, "solver": solver}})
    plan = compile(load_text(text, "<derivative>"), batch=batch)
    return FusedSimulation(plan).run()


KICK = {"st": {"type": "Step", "time": 0.5, "after": 2.0},
        "d": {"type": "Derivative", "inputs": ["st"]},
        "i": {"type": "Integrator", "inputs": ["d"]}}


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_derivative_passes_a_steps_whole_kick_on_every_solver(solver, dt):
    """Step(2 at 0.5 s) -> Derivative -> Integrator ends at 2 (main gave 1.5 on heun and
    1.389 on rk4 at any dt: the stages saw the step's value over the previous step's time)."""
    rec = _run(KICK, {"i": "i", "d": "d"}, solver, dt, 1.0)
    i, d = rec["i"], rec["d"]
    assert i[-1] == pytest.approx(2.0, abs=1e-12)
    k = round(0.5 / dt)                      # the step whose start sees the jump
    assert d[k] == 2.0 / dt and np.count_nonzero(d) == 1
    assert np.all(i[:k + 1] == 0.0) and i[k + 1] == pytest.approx(2.0, abs=1e-12)  # over [t_k, t_k+1)


@pytest.mark.parametrize("solver", SOLVERS)
def test_derivative_conserves_the_kick_in_the_recorded_signals(solver):
    """dt * (out(t_0) + ... + out(t_n)) == in(t_n) - in(0) and an Integrator of it reads
    in(t_n-1) - in(0) at t_n, for a vector input with jumps and smooth parts."""
    dt = 0.01
    blocks = {"st": {"type": "Step", "time": 0.3, "before": [1.0, 0.0, -2.0], "after": [3.0, -1.0, 5.0]},
              "s": {"type": "Sine", "amplitude": [1.0, 2.0, 0.5], "frequency": 1.0, "bias": 0.5},
              "s7": {"type": "Sine", "amplitude": [0.0, -1.0, 3.0], "frequency": 7.0, "phase": 0.3},
              "u": {"type": "Sum", "signs": "+++", "inputs": ["st", "s", "s7"]},
              "d": {"type": "Derivative", "inputs": ["u"]},
              "i": {"type": "Integrator", "inputs": ["d"]}}
    rec = _run(blocks, {"u": "u", "d": "d", "i": "i"}, solver, dt, 1.0)
    u, d, i = rec["u"], rec["d"], rec["i"]
    assert u.shape == d.shape == i.shape == (101, 3)
    np.testing.assert_allclose(dt * np.cumsum(d, axis=0), u - u[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(i[1:], u[:-1] - u[0], rtol=0, atol=1e-12)


def test_derivative_of_a_batch_is_each_run_alone():
    heights = [2.0, -1.0, 0.25]
    batch = [{"st.after": h} for h in heights]
    rec = _run(KICK, {"i": "i", "d": "d"}, "rk4", 1e-3, 1.0, batch=batch)
    for j, h in enumerate(heights):
        alone = _run({**KICK, "st": {**KICK["st"], "after": h}}, {"i": "i", "d": "d"}, "rk4", 1e-3, 1.0)
        np.testing.assert_array_equal(rec.column("i")[:, j], alone["i"])
        np.testing.assert_array_equal(rec.column("d")[:, j], alone["d"])
        assert alone["i"][-1] == pytest.approx(h, abs=1e-12)


def _max_error_to_cos(solver: str, dt: float) -> float:
    sine = {"type": "Sine", "frequency": "1 / (2 * pi)"}  # sin(t)
    rec = _run({"s": sine, "d": {"type": "Derivative", "inputs": ["s"]}}, {"d": "d"}, solver, dt, 2.0)
    t, d = rec.time[1:], rec["d"][1:]  # out(0) = 0 by definition: no previous sample
    return float(np.max(np.abs(d - np.cos(t))))


def _slope(dts, errors) -> float:
    return float(np.polyfit(np.log10(dts), np.log10(errors), 1)[0])


@pytest.mark.parametrize("solver", SOLVERS)
def test_derivative_of_a_sine_converges_to_the_cosine_at_first_order(solver):
    dts = [1e-2, 1e-3, 1e-4]
    errors = [_max_error_to_cos(solver, dt) for dt in dts]
    # out(t_k) = cos(t_k) + (dt/2) sin(t_k) + O(dt^2): the error is dt/2 at its largest (t = pi/2)
    assert errors[-1] == pytest.approx(0.5e-4, rel=1e-3)
    assert 0.98 < _slope(dts, errors) < 1.02


# an ideal PID, Kp + Ki/s + Kd s, around the plant 1/(s^2 + 2 s + 2), a unit step of the set point
KP, KI, KD, T_STEP = 2.0, 1.0, 0.5, 0.5
PID_LOOP = {"r": {"type": "Step", "time": T_STEP, "after": 1.0},
            "e": {"type": "Sum", "signs": "+-", "inputs": ["r", "y"]},
            "kp": {"type": "Gain", "gain": KP, "inputs": ["e"]},
            "ie": {"type": "Integrator", "inputs": ["e"]},
            "ki": {"type": "Gain", "gain": KI, "inputs": ["ie"]},
            "de": {"type": "Derivative", "inputs": ["e"]},
            "kd": {"type": "Gain", "gain": KD, "inputs": ["de"]},
            "u": {"type": "Sum", "signs": "+++", "inputs": ["kp", "ki", "kd"]},
            "y": {"type": "TransferFunction", "num": [1.0], "den": [1.0, 2.0, 2.0], "inputs": ["u"]}}


def _pid_loop_exact(t: np.ndarray) -> np.ndarray:
    """y of the loop from its closed-loop transfer function (scipy, matrix exponentials):
    C P / (1 + C P) with C = (Kd s^2 + Kp s + Ki) / s and P = 1 / (s^2 + 2 s + 2)."""
    closed = signal.lti([KD, KP, KI], [1.0, 2.0 + KD, 2.0 + KP, KI])
    y = np.zeros_like(t)
    after = t >= T_STEP
    y[after] = signal.step(closed, T=t[after] - T_STEP)[1]
    return y


@pytest.mark.parametrize("solver", SOLVERS)
def test_ideal_pid_with_a_derivative_converges_to_its_transfer_function(solver):
    """The error against the transfer function falls tenfold per decade of dt (main: 0.03 on
    heun and 0.037 on rk4 at dt = 1e-2, 1e-3 and 1e-4 alike)."""
    dts = [1e-2, 1e-3, 1e-4]
    errors = []
    for dt in dts:
        rec = _run(PID_LOOP, {"y": "y"}, solver, dt, 3.0)
        errors.append(float(np.max(np.abs(rec["y"] - _pid_loop_exact(rec.time)))))
    assert errors[-1] < 1e-4
    for coarse, fine in zip(errors, errors[1:]):
        assert 5.0 < coarse / fine < 20.0, errors  # first order: the derivative is one step late
    assert 0.95 < _slope(dts, errors) < 1.05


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
