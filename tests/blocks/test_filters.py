"""Filters (#12 item 4): LowPass against scipy.signal.lfilter, KalmanFilter against a hand-written
numpy filter on random systems, ComplementaryFilter's corner frequency and its complement,
AttitudeEstimator (Mahony) converging from wrong attitudes on a QuadcopterRigidBody fed through
an IMU and tracking a 60-degree bank."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import signal

from blockrun.blocks.filters import AttitudeEstimator, ComplementaryFilter, KalmanFilter, LowPass, accel_angles
from blockrun.blocks.rigidbody import quaternion_from_angles, rotation_columns
from blockrun.engine import DiagramError, Simulation, compile, load_text
from blockrun.engine.testing import BlockUnderTest

LOWPASS = """
blockrun: 1
name: lowpass
simulation: {{t_end: 2.0, dt: 1.0e-3}}
blocks:
  s1: {{type: Sine, amplitude: 1.0, frequency: 3.0}}
  s2: {{type: Sine, amplitude: 0.4, frequency: 17.0, phase: 0.3, bias: 0.2}}
  s:  {{type: Sum, signs: "++", inputs: [s1, s2]}}
  f:  {{type: LowPass, cutoff_hz: {fc}, sample_time: {ts}, initial: {initial}, inputs: [s]}}
record:
  f: f
  s: s
"""


@pytest.mark.parametrize("fc, ts", [(2.0, 0.01), (5.0, 0.005), (1.0, 0.001)])
def test_lowpass_equals_scipy_lfilter_at_the_samples(fc, ts):
    res = Simulation(compile(load_text(LOWPASS.format(fc=fc, ts=ts, initial=0.0)))).run()
    every = round(ts / 1e-3)
    u, y = res["s"][::every], res["f"][::every]
    a = math.exp(-2 * math.pi * fc * ts)
    np.testing.assert_allclose(y, signal.lfilter([1 - a], [1, -a], u), rtol=1e-12, atol=1e-15)
    held = res["f"].reshape(-1)[: every * (len(res["f"]) // every)].reshape(-1, every)
    assert np.all(held == held[:, :1]), "the output holds between samples"


def test_lowpass_starts_from_initial_and_has_unit_dc_gain():
    b = BlockUnderTest(LowPass, cutoff_hz=2.0, sample_time=0.01, initial=[1.0, -2.0], in_shapes=[(2,)])
    a = math.exp(-2 * math.pi * 2.0 * 0.01)
    np.testing.assert_allclose(b.output([3.0, 3.0], xd=[1.0, -2.0]), [a + 3 * (1 - a), -2 * a + 3 * (1 - a)],
                               rtol=1e-15)
    np.testing.assert_array_equal(b.update([5.0, 5.0], xd=[5.0, 5.0]), [5.0, 5.0])


# -- KalmanFilter ------------------------------------------------------------------------------------

def _random_system(seed: int, n: int, m: int, q: int):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 0.4 + np.eye(n) * 0.5
    B, C = rng.normal(size=(n, m)), rng.normal(size=(q, n))
    L, M = rng.normal(size=(n, n)), rng.normal(size=(q, q))
    return A, B, C, 0.1 * L @ L.T + 0.01 * np.eye(n), 0.2 * M @ M.T + 0.05 * np.eye(q), rng.normal(size=n)


def _reference_kalman(A, B, C, Q, R, x0, P0, us, ys):
    """Textbook filter, one sample at a time with inv(): predict with u[k], update with y[k]."""
    x, P, xs, ps = x0.copy(), P0.copy(), [], []
    for u, y in zip(us, ys):
        x = A @ x + B @ u
        P = A @ P @ A.T + Q
        K = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        x = x + K @ (y - C @ x)
        IKC = np.eye(len(x)) - K @ C
        P = IKC @ P @ IKC.T + K @ R @ K.T
        xs.append(x)
        ps.append(np.diag(P).copy())
    return np.array(xs), np.array(ps)


def _matrix(a: np.ndarray) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in a) + "]"


@pytest.mark.parametrize("seed, n, m, q", [(1, 3, 1, 2), (2, 2, 2, 1), (3, 4, 2, 3)])
def test_kalman_filter_equals_a_hand_written_numpy_filter(seed, n, m, q):
    A, B, C, Q, R, x0 = _random_system(seed, n, m, q)
    u_src = "[" + ", ".join(f"{0.5 + 0.1 * j}" for j in range(m)) + "]" if m > 1 else "0.5"
    text = f"""
blockrun: 1
name: kalman
simulation: {{t_end: 1.0, dt: 1.0e-3}}
blocks:
  u: {{type: Sine, amplitude: {u_src}, frequency: 1.3}}
  y: {{type: Sine, amplitude: {[1.0 + j for j in range(q)] if q > 1 else 1.0}, frequency: 2.1, phase: 0.4}}
  kf: {{type: KalmanFilter, sample_time: 0.02, A: {_matrix(A)}, B: {_matrix(B)}, C: {_matrix(C)},
       Q: {_matrix(Q)}, R: {_matrix(R)}, x0: {list(map(float, x0))}, inputs: [u, y]}}
record:
  u: u
  y: y
  x: kf.x
  P: kf.P_diag
"""
    res = Simulation(compile(load_text(text))).run()
    every = 20
    us = res["u"][::every].reshape(-1, m)
    ys = res["y"][::every].reshape(-1, q)
    xs, ps = _reference_kalman(A, B, C, Q, R, x0, np.eye(n), us, ys)
    np.testing.assert_allclose(res["x"][::every], xs, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res["P"][::every], ps, rtol=1e-12, atol=1e-14)


def test_kalman_filter_shapes_are_checked_at_load_with_the_matrix_named():
    text = """
blockrun: 1
name: bad_kalman
blocks:
  y: {type: Constant, value: 1.0}
  kf: {type: KalmanFilter, A: [[1, 0], [0, 1]], B: [[0], [1]], C: [[1, 0]], Q: [[1, 0], [0, 1]],
       R: [[1, 0], [0, 1]], inputs: [y, y]}
"""
    with pytest.raises(DiagramError, match=r"R must be p x p = 1 x 1 \(C has 1 rows\), got 2 x 2"):
        compile(load_text(text))


# -- ComplementaryFilter -------------------------------------------------------------------------

G = 9.8
TAU, TS = 0.5, 0.01


def _complementary_run(gyro_amplitude: float, accel_amplitude: float, w: float) -> tuple[np.ndarray, np.ndarray]:
    """phi (output) over 20 s for a true roll A sin(w t): the gyro sees its rate times gyro_amplitude / A,
    the accelerometer gravity tilted by accel_amplitude sin(w t)."""
    text = f"""
blockrun: 1
name: complementary
simulation: {{t_end: 20.0, dt: {TS}}}
blocks:
  rate: {{type: Sine, amplitude: {gyro_amplitude * w}, frequency: {w / (2 * math.pi)}, phase: {math.pi / 2}}}
  zero: {{type: Constant, value: 0.0}}
  gyro: {{type: Mux, n: 3, inputs: [rate, zero, zero]}}
  roll: {{type: Sine, amplitude: {accel_amplitude}, frequency: {w / (2 * math.pi)}}}
  ay: {{type: Expression, expression: "{G} * sin(r)", ports: [r], inputs: [roll]}}
  az: {{type: Expression, expression: "{G} * cos(r)", ports: [r], inputs: [roll]}}
  accel: {{type: Mux, n: 3, inputs: [zero, ay, az]}}
  cf: {{type: ComplementaryFilter, time_constant: {TAU}, sample_time: {TS}, inputs: [gyro, accel]}}
record:
  angles: cf.angles
"""
    res = Simulation(compile(load_text(text))).run()
    return res.time, res["angles"][:, 0]


def _amplitude(t: np.ndarray, y: np.ndarray, w: float) -> complex:
    """The complex amplitude of y at w over the last 10 s (steady state), by least squares."""
    keep = t >= 10.0
    basis = np.stack([np.sin(w * t[keep]), np.cos(w * t[keep])], axis=1)
    (s, c), *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    return complex(s, c)


def test_complementary_filter_low_passes_the_accelerometer_at_its_corner():
    w = 1.0 / TAU  # the corner: |H| = 1 / sqrt(2) for the continuous first order
    t, phi = _complementary_run(0.0, 0.1, w)
    alpha = TAU / (TAU + TS)
    exact = (1 - alpha) / abs(1 - alpha * np.exp(-1j * w * TS))  # the discrete filter's gain at w
    assert abs(_amplitude(t, phi, w)) / 0.1 == pytest.approx(exact, rel=1e-3)
    assert exact == pytest.approx(1 / math.sqrt(2), rel=0.01)


def test_complementary_filter_tracks_the_true_angle_when_gyro_and_accelerometer_agree():
    w = 1.0 / TAU
    t, phi = _complementary_run(0.1, 0.1, w)
    truth = 0.1 * np.sin(w * t)
    assert np.abs(phi - truth)[t >= 10.0].max() < 1e-3  # the complement: low-pass + high-pass = 1 (7.0e-4)


def test_accelerometer_angles_at_rest():
    phi, theta = accel_angles(np.array([-G * math.sin(0.3)]), np.array([G * math.cos(0.3) * math.sin(0.2)]),
                              np.array([G * math.cos(0.3) * math.cos(0.2)]))
    assert phi[0] == pytest.approx(0.2, abs=1e-15) and theta[0] == pytest.approx(0.3, abs=1e-15)


def test_complementary_filter_integrates_yaw_from_the_body_rates():
    b = BlockUnderTest(ComplementaryFilter, time_constant=TAU, sample_time=TS, in_shapes=[(3,), (3,)])
    out = b.output([0.0, 0.0, 2.0], [0.0, 0.0, G], xd=[0.0, 0.0, 1.0])
    np.testing.assert_allclose(out, [0.0, 0.0, 1.0 + TS * 2.0], atol=1e-15)


def test_the_filters_are_registered_with_their_documented_ports():
    assert [p.name for p in ComplementaryFilter.inputs] == ["gyro", "accel"]
    kf = BlockUnderTest(KalmanFilter, A=[[1.0]], B=[[0.0]], C=[[1.0]], Q=[[1e-4]], R=[[0.01]],
                        in_shapes=[(), ()])
    # one sample from x0 = 0, P0 = 1: P- = 1.0001, K = P- / (P- + R), x = K y
    k = 1.0001 / 1.0101
    x, p_diag = kf.output(0.0, 2.0)
    assert x[0] == pytest.approx(2 * k, rel=1e-14)
    assert p_diag[0] == pytest.approx((1 - k) ** 2 * 1.0001 + k * k * 0.01, rel=1e-14)


# -- AttitudeEstimator ----------------------------------------------------------------------------


def _estimator(**kw):
    n_in = 3 if kw.get("use_magnetometer") else 2
    return BlockUnderTest("AttitudeEstimator", in_shapes=[(3,)] * n_in, **kw)


def _rotation(phi: float, theta: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
    """The quaternion (4,) and the matrix R (3, 3), body -> world, of ZYX angles."""
    q = quaternion_from_angles(np.array([phi]), np.array([theta]), np.array([psi]))
    return q[0], np.array(rotation_columns(*q.T)).reshape(3, 3)


def _angle_between(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle [rad] between unit quaternions (..., 4)."""
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(q1 * q2, axis=-1)), 0.0, 1.0))


def test_attitude_estimator_ports_follow_use_magnetometer():
    assert [p.name for p in _estimator().block.input_ports()] == ["gyro", "accel"]
    assert [p.name for p in _estimator(use_magnetometer=1).block.input_ports()] == ["gyro", "accel", "field"]
    assert [p.name for p in AttitudeEstimator.outputs] == ["quaternion", "angles"]


def test_attitude_estimator_one_sample_by_hand():
    """From the identity, gyro 0, an accelerometer tilted about X: e = a/|a| x e_z = (a_y/|a|, 0, 0);
    the bias takes -k_I Ts e and the quaternion turns about X by k_P e_x Ts."""
    b = _estimator(kp=2.0, ki=0.5, sample_time=0.01)
    a = np.array([0.0, 3.0, 4.0])                                    # |a| = 5: e_x = 0.6
    xd = b.update([0.0, 0.0, 0.0], a)
    half = 0.5 * 0.01 * 2.0 * 0.6
    np.testing.assert_allclose(xd, [math.cos(half), math.sin(half), 0.0, 0.0, -0.5 * 0.01 * 0.6, 0.0, 0.0],
                               rtol=1e-14, atol=1e-17)
    q, angles = b.output([0.0, 0.0, 0.0], a)
    np.testing.assert_allclose(q, xd[:4], rtol=1e-15)
    np.testing.assert_allclose(angles, [2.0 * half, 0.0, 0.0], atol=1e-15)   # a roll toward the tilt


def test_attitude_estimator_integrates_the_gyro_exactly_when_measurements_agree():
    """At the true attitude, with the accelerometer and field consistent after the turn, the
    estimate is the exact rotation by the body rate (no correction)."""
    b = _estimator(use_magnetometer=1, angles0=[0.3, -0.2, 1.0], sample_time=0.01)
    w = np.array([0.4, -0.3, 0.8])
    q0, _ = _rotation(0.3, -0.2, 1.0)
    angle = np.linalg.norm(w) * 0.01
    turn = np.r_[math.cos(angle / 2), math.sin(angle / 2) * w / np.linalg.norm(w)]
    w0, v0 = q0[0], q0[1:]
    w1, v1 = turn[0], turn[1:]
    q1 = np.r_[w0 * w1 - v0 @ v1, w0 * v1 + w1 * v0 + np.cross(v0, v1)]     # q0 * turn
    r1 = np.array(rotation_columns(*q1[:, None])).reshape(3, 3)
    q, _ = b.output(w, r1.T @ [0.0, 0.0, 9.8], r1.T @ [20.0, 0.0, -45.0])
    np.testing.assert_allclose(q, q1, atol=1e-14)


def test_attitude_estimator_refuses_a_field_without_a_horizontal_part():
    with pytest.raises(ValidationError, match="field_world"):
        AttitudeEstimator.Params(use_magnetometer=True, field_world=[0.0, 0.0, -45.0])
    AttitudeEstimator.Params(field_world=[0.0, 0.0, -45.0])                  # unused without the magnetometer


def test_attitude_estimator_batch_invariance():
    params = [{"use_magnetometer": 1, "kp": k, "angles0": [0.1 * k, 0.0, -0.2]} for k in (0.5, 1.0, 2.0)]
    inputs = [([0.1, 0.2, -0.3], [1.0, -2.0, 9.0], [15.0, 5.0, -40.0])] * 3
    BlockUnderTest.batch_invariant("AttitudeEstimator", params, inputs=inputs, in_shapes=[(3,)] * 3)


def test_attitude_estimator_tracks_a_60_degree_bank_on_a_rate_table():
    """A body rolled smoothly from 0 to 60 degrees in 1 s while turning at 0.5 rad/s, its gyro,
    accelerometer and magnetometer read exactly (a rate table: the specific force is gravity's).
    Started at the truth, the estimate stays within 0.5 degree and ends within 0.1 degree."""
    ts, bank = 0.005, math.radians(60.0)
    b = _estimator(use_magnetometer=1, sample_time=ts)
    xd, errors = b.initial_dstate(), []
    for k in range(600):
        t = k * ts
        s = min(t, 1.0)
        phi, dphi = bank * (1.0 - math.cos(math.pi * s)) / 2.0, (bank * math.pi / 2.0 * math.sin(math.pi * s)
                                                               if t < 1.0 else 0.0)
        psi, dpsi = 0.5 * t, 0.5
        gyro = [dphi, dpsi * math.sin(phi), dpsi * math.cos(phi)]       # body rates at theta = 0
        q, r = _rotation(phi, 0.0, psi)
        inputs = (gyro, r.T @ [0.0, 0.0, 9.8], r.T @ [20.0, 0.0, -45.0])
        estimate, angles = b.output(*inputs, t=t, xd=xd)
        xd = b.update(*inputs, t=t, xd=xd)
        errors.append(_angle_between(estimate, q))
    assert math.degrees(max(errors)) < 0.5
    assert math.degrees(errors[-1]) < 0.1
    np.testing.assert_allclose(angles, [bank, 0.0, 0.5 * 599 * ts], atol=math.radians(0.1))


ESTIMATOR_FLIGHT = """
blockrun: 1
params: {{wh: {hover}}}
simulation: {{t_end: {t_end}, dt: 0.02, solver: rk4}}
blocks:
  rotors: {{type: Constant, value: [wh, -wh, wh, -wh]}}
  body:   {{type: QuadcopterRigidBody, kd: 0.0, ground: {ground}, angles0: {angles}, rates0: {rates},
           inputs: [rotors]}}
  imu:    {{type: IMU, sample_time: 0.02, gyro_noise_density: 0, gyro_bias_random_walk: 0,
           accel_noise_density: 0, accel_bias_random_walk: 0, inputs: [body.rates, body.specific_force]}}
  mag:    {{type: Magnetometer, sample_time: 0.02, noise_std: 0, inputs: [body.quaternion]}}
  est:    {{type: AttitudeEstimator, kp: 2.0, ki: {ki}, use_magnetometer: {mag}, angles0: [0.0, 0.0, 0.0],
           sample_time: 0.02, inputs: {inputs}}}
record: {{truth: body.quaternion, estimate: est.quaternion, angles: est.angles, true_angles: body.angles}}
"""


def _estimator_flight(*, hover: bool, angles, rates=(0.0, 0.0, 0.0), mag=True, ki=0.0, t_end=6.0):
    text = ESTIMATOR_FLIGHT.format(
        hover="sqrt(5.0 * 9.8 / (4 * 1.9851e-4))" if hover else 0.0, t_end=t_end, ground=0 if hover else 1,
        angles=list(angles), rates=list(rates), ki=ki, mag=int(mag),
        inputs="[imu.gyro, imu.accel, mag]" if mag else "[imu.gyro, imu.accel]")
    return Simulation(compile(load_text(text))).run()


def test_attitude_estimator_converges_on_a_body_at_rest_at_a_60_degree_bank():
    """QuadcopterRigidBody resting on the ground at (60, -20, 45) degrees, its IMU and magnetometer
    noiseless, the estimator started at the identity (a 73-degree error)."""
    rec = _estimator_flight(hover=False, angles=[math.radians(60.0), math.radians(-20.0), math.radians(45.0)])
    err = _angle_between(rec["truth"], rec["estimate"])
    assert math.degrees(err[0]) > 60.0
    assert math.degrees(err[-1]) < 0.01
    np.testing.assert_allclose(rec["angles"][-1], np.radians([60.0, -20.0, 45.0]), atol=2e-4)


def test_attitude_estimator_converges_on_a_spinning_hovering_body():
    """Hovering (thrust = weight, level) and spinning about Z_B at 1 rad/s from a heading of 90 degrees;
    the estimator starts at the identity and must find the heading from the magnetometer while the
    body turns."""
    rec = _estimator_flight(hover=True, angles=[0.0, 0.0, math.radians(90.0)], rates=[0.0, 0.0, 1.0])
    err = _angle_between(rec["truth"], rec["estimate"])
    np.testing.assert_allclose(rec["true_angles"][-1, 2], math.atan2(math.sin(0.5 * math.pi + 6.0),
                                                                     math.cos(0.5 * math.pi + 6.0)), atol=1e-9)
    assert math.degrees(err[0]) > 80.0
    assert math.degrees(err[-1]) < 0.01


def test_attitude_estimator_without_magnetometer_finds_roll_and_pitch_only():
    rec = _estimator_flight(hover=False, angles=[math.radians(-35.0), math.radians(50.0), math.radians(30.0)],
                            mag=False)
    np.testing.assert_allclose(rec["angles"][-1, :2], np.radians([-35.0, 50.0]), atol=2e-4)
    assert abs(rec["angles"][-1, 2] - math.radians(30.0)) > math.radians(10.0)   # yaw is not observable


def test_attitude_estimator_learns_a_constant_gyro_bias():
    """With k_I > 0 the integral term estimates a constant gyro bias and the attitude error vanishes;
    without it the estimate keeps an offset of about bias / k_P."""
    bias, ts = np.array([0.02, -0.03, 0.01]), 0.01
    q, r = _rotation(0.3, 0.2, -0.5)
    inputs = (bias, r.T @ [0.0, 0.0, 9.8], r.T @ [20.0, 0.0, -45.0])   # at rest: the gyro reads its bias

    def final_error(ki: float) -> tuple[float, np.ndarray]:
        b = _estimator(use_magnetometer=1, kp=4.0, ki=ki, angles0=[0.3, 0.2, -0.5], sample_time=ts)
        xd = b.initial_dstate()
        for k in range(1000):
            xd = b.update(*inputs, t=k * ts, xd=xd)
        return float(_angle_between(xd[:4], q)), xd[4:]

    offset, _ = final_error(0.0)
    assert offset == pytest.approx(np.linalg.norm(bias) / 4.0, rel=0.05)
    error, learned = final_error(4.0)                                  # s^2 + 4 s + 4: critically damped
    assert math.degrees(error) < 0.01
    np.testing.assert_allclose(learned, bias, atol=1e-4)


def test_estimator_with_magnetometer_in_fused_batch_code_equals_the_interpreter():
    """A batch with a field per instance: the fused batch code (traced) gives the interpreter's
    estimates (to the declared ulp of the trigonometry), instance by instance."""
    from blockrun.engine.backends.fused import FusedSimulation
    from blockrun.engine.plan.codegen import generate
    text = """
blockrun: 1
name: att_batch
simulation: {t_end: 0.2, dt: 0.01}
blocks:
  gyro: {type: Constant, value: [0.1, -0.2, 0.3]}
  accel: {type: Constant, value: [0.5, -0.4, 9.7]}
  field: {type: Constant, value: [18.0, 3.0, -44.0]}
  att: {type: AttitudeEstimator, kp: 2.0, use_magnetometer: true, inputs: [gyro, accel, field]}
record: {q: att.quaternion, angles: att.angles}
"""
    batch = [{"att.field_world": [20.0, 0.0, -45.0]}, {"att.field_world": [0.0, 20.0, -45.0]},
             {"att.field_world": [10.0, -10.0, 30.0]}]
    plan = compile(load_text(text), batch=batch)
    ref = Simulation(plan).run()
    out = FusedSimulation(plan, generate(plan, batch=True)).run()
    np.testing.assert_allclose(out.table(), ref.table(), rtol=1e-13, atol=1e-15)
    assert not np.allclose(ref["q"][-1, 0], ref["q"][-1, 1])      # the fields differ, so do the estimates
