"""Filters: LowPass, ComplementaryFilter, KalmanFilter, AttitudeEstimator (the paper's future work:
"modeling of real sensors with applying various filters for them").

All are sampled at ``sample_time`` (-1: the diagram's base step). At every sample, t = 0
included, the output is computed from the block's previous state and the inputs *now*, stored
as the new state, and held until the next sample (feedthrough: a filter's estimate at a sample
uses that sample's measurement). Angles are radians; time in seconds.
"""
from __future__ import annotations

import math
from typing import Annotated, Optional

import numpy as np
from pydantic import Field, model_validator

from blockrun.engine import (INHERIT, Boolean, Bounds, Length, Matrix, ParamsModel, Port, ScalarOrVector, ShapeError, Vector,
                             broadcast, lift, register)
from blockrun.engine.model.block import param_error, shape_text
from blockrun.engine.model.params import field_error

from .discrete import _TS_DOC, SampleTime, _Sampled
from .navsensors import FIELD_WORLD
from .quadcopter import _non_negative, _positive
from .rigidbody import angles_from_quaternion, quaternion_from_angles, rotation_columns


# ----------------------------------------------------------------------------------------------


class _LowPassParams(ParamsModel):
    cutoff_hz: _positive("Hz") = Field(..., description="cutoff frequency f_c, > 0 [Hz]")
    sample_time: SampleTime = Field(INHERIT, description=_TS_DOC)
    initial: ScalarOrVector = Field(0.0, description="the previous output y[-1] at the first sample [unit of in]")


@register
class LowPass(_Sampled):
    """Discrete first-order low-pass: ``y[k] = a y[k-1] + (1 - a) in[k]``, ``a = exp(-2 pi f_c Ts)``.

    The pole a is the exact discretisation of ``1 / (s / (2 pi f_c) + 1)``; the DC gain is 1.
    ``y[-1] = initial``, so the first sample (t = 0) gives ``a initial + (1 - a) in[0]``:
    with ``initial = 0`` this is ``scipy.signal.lfilter([1 - a], [1, -a], in)``.
    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, broadcast of ``in`` and
    ``initial``, held between samples). Units: out has the unit of in; cutoff_hz in Hz.
    """

    example = {"cutoff_hz": 5.0}
    family = "filters"
    unit_from_inputs = ("in",)
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    Params = _LowPassParams
    broadcast_params = ("initial",)

    def infer_shapes(self, in_shapes):
        if in_shapes[0] is None:
            return [None]
        try:
            return [broadcast(tuple(in_shapes[0]), self.param_shape("initial"))]
        except ValueError:
            raise ShapeError(f"in is a {shape_text(tuple(in_shapes[0]))} but initial is a "
                             f"{shape_text(self.param_shape('initial'))}", "in",
                             "give initial the input's length, or a scalar") from None

    def fallback_shapes(self):
        return [self.param_shape("initial")]

    def dstate_shape(self, p):
        return p.out_shapes[0]

    def initial_dstate(self, p):
        return p.initial

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        rank = len(shapes.outputs[0]) if shapes.outputs else 0
        with np.errstate(over="ignore"):  # a cutoff far above 1/Ts: the pole is 0, the input passes
            pole = np.exp(-2.0 * np.pi * p.cutoff_hz * p.Ts)
        p.a = pole.reshape(pole.shape + (1,) * max(rank - (pole.ndim - 1), 0))
        return p

    def output(self, t, u, x, xd, p):
        return p.a * xd + (1.0 - p.a) * lift(u[0], xd.ndim)

    def update(self, t, u, x, xd, p):
        return self.output(t, u, x, xd, p)


# ----------------------------------------------------------------------------------------------


class _ComplementaryParams(ParamsModel):
    time_constant: _positive("s") = Field(..., description="time constant tau: the accelerometer's angles are "
                                                           "trusted below 1 / (2 pi tau) Hz, the gyro's above [s]")
    sample_time: SampleTime = Field(INHERIT, description=_TS_DOC)
    initial: Vector = Field([0.0, 0.0, 0.0], description="angles (phi, theta, psi) before the first sample [rad]")

    @model_validator(mode="after")
    def _three(self) -> "_ComplementaryParams":
        if len(self.initial) != 3:
            raise field_error(self, "initial", f"initial must be 3 angles (phi, theta, psi), got {len(self.initial)}")
        return self


def accel_angles(ax, ay, az):
    """Roll and pitch (phi about X, theta about Y) of the gravity direction seen by an accelerometer
    at rest: ``phi = atan2(ay, az)``, ``theta = atan2(-ax, sqrt(ay^2 + az^2))``."""
    return np.arctan2(ay, az), np.arctan2(-ax, np.sqrt(ay * ay + az * az))


@register
class ComplementaryFilter(_Sampled):
    """Attitude from a gyro and an accelerometer: the gyro's integral, corrected slowly by gravity.

    At each sample, with ``alpha = tau / (tau + Ts)``, the body rates turned into angle rates
    ``eta' = W(eta) omega_B`` (ZYX kinematics at the previous estimate) and the accelerometer's
    roll and pitch (`accel_angles`):
        phi[k]   = alpha (phi[k-1]   + Ts phi')   + (1 - alpha) phi_acc[k]
        theta[k] = alpha (theta[k-1] + Ts theta') + (1 - alpha) theta_acc[k]
        psi[k]   = psi[k-1] + Ts psi'              (gravity says nothing about yaw)
    For the accelerometer's angles the corner is ``1 / (2 pi tau)`` Hz: a first-order low-pass;
    the gyro's are high-passed by the complement. Valid for |theta| < 90 degrees (W is singular
    there); the accelerometer's angles assume little acceleration besides gravity.
    Ports: ``gyro`` (float, vector of 3: body rates p, q, r [rad/s]), ``accel`` (float, vector of
    3: specific force in the body frame [m/s^2]) -> ``angles`` (float, vector of 3 [rad]).
    """

    example = {"time_constant": 0.5}
    family = "filters"
    max_ulps = 1
    ulps_reason = ("scalar generated code uses the math module's tan, sin, cos and atan2, which may round "
                   "an ulp differently from numpy's")
    inputs = (Port("gyro", shape=(3,), unit="rad/s"), Port("accel", shape=(3,), unit="m/s^2"))
    outputs = (Port("angles", shape=(3,), unit="rad"),)
    Params = _ComplementaryParams

    def infer_shapes(self, in_shapes):
        for name, shape in zip(("gyro", "accel"), in_shapes):
            if shape is not None and tuple(shape) != (3,):
                raise ShapeError(f"{name} is a {shape_text(tuple(shape))}; expected a vector of 3", name)
        return [(3,)]

    def fallback_shapes(self):
        return [(3,)]

    def dstate_shape(self, p):
        return (3,)

    def initial_dstate(self, p):
        return np.asarray(self.params.initial, dtype=float)

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        p.alpha = p.time_constant / (p.time_constant + p.Ts)
        return p

    def output(self, t, u, x, xd, p):
        gyro, accel = u
        phi, theta = xd[:, 0], xd[:, 1]
        wp, wq, wr = gyro[:, 0], gyro[:, 1], gyro[:, 2]
        sphi, cphi, tth, cth = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
        rates = (wp + (wq * sphi + wr * cphi) * tth, wq * cphi - wr * sphi, (wq * sphi + wr * cphi) / cth)
        phi_acc, theta_acc = accel_angles(accel[:, 0], accel[:, 1], accel[:, 2])
        alpha = p.alpha
        return np.stack([alpha * (phi + p.Ts * rates[0]) + (1.0 - alpha) * phi_acc,
                         alpha * (theta + p.Ts * rates[1]) + (1.0 - alpha) * theta_acc,
                         xd[:, 2] + p.Ts * rates[2]], axis=1)

    def update(self, t, u, x, xd, p):
        return self.output(t, u, x, xd, p)


# ----------------------------------------------------------------------------------------------


def _dims(m: list, what: str) -> tuple[int, int]:
    rows = len(m)
    cols = {len(r) for r in m}
    if rows == 0 or len(cols) != 1 or 0 in cols:
        raise ValueError(f"{what} must be a non-empty matrix with rows of equal length")
    return rows, cols.pop()


class _KalmanParams(ParamsModel):
    A: Matrix = Field(..., description="state transition matrix, n x n [-]")
    B: Matrix = Field(..., description="input matrix, n x m [state unit / input unit]")
    C: Matrix = Field(..., description="measurement matrix, p x n [measurement unit / state unit]")
    Q: Matrix = Field(..., description="process noise covariance per sample, n x n [state unit^2]")
    R: Matrix = Field(..., description="measurement noise covariance, p x p [measurement unit^2]")
    x0: Optional[Vector] = Field(None, description="initial estimate, n values; zeros if omitted [state unit]")
    P0: Optional[Matrix] = Field(None, description="initial covariance, n x n; the identity if omitted "
                                                   "[state unit^2]")
    sample_time: SampleTime = Field(INHERIT, description=_TS_DOC)

    @model_validator(mode="after")
    def _shapes(self) -> "_KalmanParams":
        def dims(name: str) -> tuple[int, int]:
            try:
                return _dims(getattr(self, name), name)
            except ValueError as exc:
                raise field_error(self, name, str(exc)) from None
        n, n2 = dims("A")
        if n != n2:
            raise field_error(self, "A", f"A must be square (n x n), got {n} x {n2}")
        for name, want, text in (("B", (n, None), f"B must have n = {n} rows (A is {n} x {n})"),
                                 ("C", (None, n), f"C must have n = {n} columns (A is {n} x {n})"),
                                 ("Q", (n, n), f"Q must be n x n = {n} x {n}")):
            r, c = dims(name)
            if (want[0] is not None and r != want[0]) or (want[1] is not None and c != want[1]):
                raise field_error(self, name, f"{text}, got {r} x {c}")
        p = dims("C")[0]
        if dims("R") != (p, p):
            r, c = dims("R")
            raise field_error(self, "R", f"R must be p x p = {p} x {p} (C has {p} rows), got {r} x {c}")
        if self.x0 is not None and len(self.x0) != n:
            raise field_error(self, "x0", f"x0 must have n = {n} values (A is {n} x {n}), got {len(self.x0)}")
        if self.P0 is not None and dims("P0") != (n, n):
            r, c = dims("P0")
            raise field_error(self, "P0", f"P0 must be n x n = {n} x {n}, got {r} x {c}")
        return self


@register
class KalmanFilter(_Sampled):
    """Discrete linear Kalman filter: the estimate of x in ``x[k+1] = A x[k] + B u[k] + w``,
    ``y[k] = C x[k] + v``, with ``cov(w) = Q`` and ``cov(v) = R``.

    At every sample, t = 0 included (starting from ``x0``, ``P0``): predict with the input now,
    ``x- = A x + B u``, ``P- = A P A' + Q``; then update with the measurement now,
    ``K = P- C' (C P- C' + R)^-1``, ``x = x- + K (y - C x-)``, and the covariance in Joseph form
    ``P = (I - K C) P- (I - K C)' + K R K'`` (it stays symmetric and positive definite). The
    outputs hold between samples.
    Ports: ``u`` (float; scalar when B has one column, else a vector of m), ``y`` (float; scalar
    when C has one row, else a vector of p) -> ``x`` (float, vector of n: the estimate),
    ``P_diag`` (float, vector of n: the estimate's variances). A, B, C, Q, R may vary per batch
    instance (same sizes).
    """

    example = {"A": [[1.0]], "B": [[0.0]], "C": [[1.0]], "Q": [[1e-4]], "R": [[0.01]]}
    family = "filters"
    Params = _KalmanParams

    def _sizes(self) -> tuple[int, int, int]:
        return len(self.params.A), len(self.params.B[0]), len(self.params.C)

    def input_ports(self):
        _, m, q = self._sizes()
        return (Port("u", shape=() if m == 1 else (m,)), Port("y", shape=() if q == 1 else (q,)))

    def output_ports(self):
        n = self._sizes()[0]
        return (Port("x", shape=(n,)), Port("P_diag", shape=(n,)))

    def infer_shapes(self, in_shapes):
        for port, shape in zip(self.input_ports(), in_shapes):
            if shape is not None and tuple(shape) != port.shape:
                raise ShapeError(f"{port.name} is a {shape_text(tuple(shape))}; expected a "
                                 f"{shape_text(port.shape)} (from the matrices' sizes)", port.name)
        return self.fallback_shapes()

    def fallback_shapes(self):
        n = self._sizes()[0]
        return [(n,), (n,)]

    def dstate_shape(self, p):
        n = self._sizes()[0]
        return (n + n * n,)

    def initial_dstate(self, p):
        n = self._sizes()[0]
        x0 = np.zeros(n) if self.params.x0 is None else np.asarray(self.params.x0, dtype=float)
        P0 = np.eye(n) if self.params.P0 is None else np.asarray(self.params.P0, dtype=float)
        return np.concatenate([x0, P0.reshape(-1)])

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        nx, m, q = self._sizes()
        for name, shape in (("A", (nx, nx)), ("B", (nx, m)), ("C", (q, nx)), ("Q", (nx, nx)), ("R", (q, q))):
            value = np.asarray(getattr(p, name), dtype=float).reshape(n, *shape)
            setattr(p, name, value)
            # entries zero in every instance: their terms are left out of the products
            setattr(p, name + "_zero", np.all(value == 0, axis=0).tolist())
        return p

    def _step(self, u, xd, p):
        """The posterior (x: n columns (N,), P: n x n columns) at this sample, from the previous
        one in xd; explicit small-matrix arithmetic (see `_Mat`), so every backend derives it."""
        nx, m, q = self._sizes()
        count = xd.shape[0]
        x = _Mat([[xd[:, i]] for i in range(nx)])
        P = _Mat([[xd[:, nx + i * nx + j] for j in range(nx)] for i in range(nx)])
        uu, yy = u[0].reshape(count, m), u[1].reshape(count, q)
        A, B, C, Q, R = (_Mat.of(p, name) for name in "ABCQR")
        x_pred = A @ x + B @ _Mat([[uu[:, j]] for j in range(m)])
        P_pred = A @ P @ A.T + Q
        PCt = P_pred @ C.T
        K = _solve_right(PCt, C @ PCt + R)                         # P- C' S^-1, S = C P- C' + R
        innovation = _Mat([[yy[:, i]] for i in range(q)]) - C @ x_pred
        x_post = x_pred + K @ innovation
        I_KC = _Mat.identity(nx) - K @ C
        P_post = I_KC @ P_pred @ I_KC.T + K @ R @ K.T              # Joseph form
        zero = np.zeros(count)
        return [x_post.at(i, 0, zero) for i in range(nx)], [[P_post.at(i, j, zero) for j in range(nx)]
                                                          for i in range(nx)]

    def output(self, t, u, x, xd, p):
        x_post, P_post = self._step(u, xd, p)
        return np.stack(x_post, axis=1), np.stack([P_post[i][i] for i in range(len(x_post))], axis=1)

    def update(self, t, u, x, xd, p):
        x_post, P_post = self._step(u, xd, p)
        return np.stack(x_post + [e for row in P_post for e in row], axis=1)


class _Mat:
    """A small matrix of (N,) columns (numpy or traced), None where an entry is zero in every
    batch instance of a param (so its terms are left out, alike on every backend). Products
    add their terms left to right."""

    def __init__(self, rows: list) -> None:
        self.rows = rows

    @classmethod
    def of(cls, p, name: str) -> "_Mat":
        value, zero = getattr(p, name), getattr(p, name + "_zero")
        return cls([[None if zero[i][j] else value[:, i, j] for j in range(len(zero[0]))]
                    for i in range(len(zero))])

    @classmethod
    def identity(cls, n: int) -> "_Mat":
        return cls([[1.0 if i == j else None for j in range(n)] for i in range(n)])

    @property
    def T(self) -> "_Mat":
        return _Mat([list(col) for col in zip(*self.rows)])

    def at(self, i: int, j: int, zero):
        e = self.rows[i][j]
        return zero if e is None else zero + e if isinstance(e, float) else e

    def _combine(self, other: "_Mat", sign: float) -> "_Mat":
        def one(a, b):
            if b is None:
                return a
            if a is None:
                return b if sign > 0 else -b
            return a + b if sign > 0 else a - b
        return _Mat([[one(a, b) for a, b in zip(ra, rb)] for ra, rb in zip(self.rows, other.rows)])

    def __add__(self, other: "_Mat") -> "_Mat":
        return self._combine(other, 1.0)

    def __sub__(self, other: "_Mat") -> "_Mat":
        return self._combine(other, -1.0)

    def __matmul__(self, other: "_Mat") -> "_Mat":
        out = []
        for row in self.rows:
            line = []
            for j in range(len(other.rows[0])):
                total = None
                for a, brow in zip(row, other.rows):
                    b = brow[j]
                    if a is None or b is None:
                        continue
                    term = b if isinstance(a, float) and a == 1.0 else a if isinstance(b, float) and b == 1.0 \
                        else a * b
                    total = term if total is None else total + term
                line.append(total)
            out.append(line)
        return _Mat(out)


def _minus_product(e, f, g):
    """``e - f g`` where None is a zero."""
    if f is None or g is None:
        return e
    return -(f * g) if e is None else e - f * g


def _solve_right(M: _Mat, S: _Mat) -> _Mat:
    """``M S^-1`` for a symmetric positive definite S (q x q): Gaussian elimination without
    pivoting (stable for such an S) on ``S' X' = M'``, then back substitution. A pivot that is
    zero in every instance divides by 0.0: the run's finite check reports it."""
    q = len(S.rows)
    a = [[S.rows[j][i] for j in range(q)] for i in range(q)]   # S'
    rhs = [list(col) for col in zip(*M.rows)]                   # M': q rows of n entries
    pivot = [0.0] * q
    for k in range(q):
        pivot[k] = 0.0 if a[k][k] is None else a[k][k]
        for i in range(k + 1, q):
            if a[i][k] is None:
                continue
            f = a[i][k] / pivot[k]
            a[i] = a[i][:k + 1] + [_minus_product(a[i][j], f, a[k][j]) for j in range(k + 1, q)]
            rhs[i] = [_minus_product(e, f, g) for e, g in zip(rhs[i], rhs[k])]
    x: list = [None] * q
    for i in range(q - 1, -1, -1):
        row = rhs[i]
        for j in range(i + 1, q):
            row = [_minus_product(v, a[i][j], xj) for v, xj in zip(row, x[j])]
        x[i] = [None if v is None else v / pivot[i] for v in row]
    return _Mat(x).T


# ----------------------------------------------------------------------------------------------


Vector3 = Annotated[Vector, Length(3), Bounds()]


class _AttitudeEstimatorParams(ParamsModel):
    kp: _non_negative("rad/s") = Field(1.0, description="proportional gain k_P: the correction's "
                                              "crossover, about k_P rad/s [rad/s]")
    ki: _non_negative("1/s^2") = Field(0.05, description="integral gain k_I of the gyro-bias "
                                              "estimate; 0 for none [1/s^2]")
    use_magnetometer: Boolean = Field(False, description="add a third input `field` and correct the heading "
                                      "with it; without it yaw is the gyro's integral [-]")
    field_world: Vector3 = Field(FIELD_WORLD, description="the magnetic field in the world frame; only the "
                                 "direction of its horizontal part is used [any unit, e.g. uT]")
    angles0: Vector3 = Field([0.0, 0.0, 0.0], description="initial estimate (phi, theta, psi), ZYX [rad]")
    sample_time: SampleTime = Field(INHERIT, description=_TS_DOC)

    @model_validator(mode="after")
    def _horizontal_field(self) -> "_AttitudeEstimatorParams":
        if self.use_magnetometer and math.hypot(self.field_world[0], self.field_world[1]) == 0.0:
            raise field_error(self, "field_world", "field_world has no horizontal part, so it gives no "
                                                   "heading; give its horizontal components or set "
                                                   "use_magnetometer: false")
        return self


def _cross(a, b):
    """a x b of two triples of (N,) arrays."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _unit(v):
    """v / |v| of a triple of (N,) arrays, and a (N,) mask of |v| > 0 (zeros where |v| = 0)."""
    norm = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    ok = norm > 1e-12
    safe = np.where(ok, norm, 1.0)
    return tuple(np.where(ok, c / safe, 0.0) for c in v), ok


def _rotate(q, rate, ts):
    """normalise(q * exp(rate ts / 2)): q (N, 4) turned by the body rate (N, 3) held for ts."""
    half = 0.5 * ts * np.sqrt(rate[:, 0] ** 2 + rate[:, 1] ** 2 + rate[:, 2] ** 2)   # |w| ts / 2
    small = half < 1e-8
    scale = np.where(small, 0.5 * ts, np.sin(half) / np.where(small, 1.0, half) * 0.5 * ts)
    dw, dx, dy, dz = np.cos(half), scale * rate[:, 0], scale * rate[:, 1], scale * rate[:, 2]
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    out = np.stack([w * dw - x * dx - y * dy - z * dz, w * dx + x * dw + y * dz - z * dy,
                    w * dy - x * dz + y * dw + z * dx, w * dz + x * dy - y * dx + z * dw], axis=1)
    return out / np.sqrt(np.sum(out * out, axis=1))[:, None]


@register
class AttitudeEstimator(_Sampled):
    """Mahony's explicit complementary filter on SO(3): quaternion attitude from gyro, accelerometer
    and (optionally) magnetometer, valid at any attitude.

    State: the unit quaternion q (w, x, y, z; body -> world, R(q), as QuadcopterRigidBody's) and
    the gyro-bias estimate b. At each sample, with v_a = R(q)^T e_z the estimated "up" in the
    body frame and a the accelerometer's reading (at rest it reads R^T (0, 0, g)):
        e = (a / |a|) x v_a  [+ m_h x R(q)^T h0 with use_magnetometer]
        b = b - k_I Ts e
        w = gyro - b + k_P e
        q = normalise(q * (cos(|w| Ts / 2), sin(|w| Ts / 2) w / |w|))   (exact for constant w)
    m_h is the field reading with its component along v_a removed and normalised, h0 the
    horizontal direction of `field_world`: the magnetometer corrects only the heading, never
    roll and pitch. A zero accelerometer reading (free fall) or field skips its correction.
    Mahony, Hamel and Pflimlin (2008) prove almost-global convergence and the integral term
    estimates a constant gyro bias, why it is chosen over Madgwick's filter (no bias estimate
    in its basic form). The accelerometer term assumes the specific force points up, i.e. no
    sustained acceleration: in a steady banked turn it pulls the estimate toward level.
    Ports: ``gyro`` (float, vector of 3: body rates [rad/s]), ``accel`` (float, vector of 3:
    specific force, body frame [m/s^2]), ``field`` (float, vector of 3, body frame [any unit];
    only with ``use_magnetometer: true``) -> ``quaternion`` (vector of 4 [1]), ``angles``
    (vector of 3: phi, theta, psi of R = Rz(psi) Ry(theta) Rx(phi) [rad]). Outputs hold
    between samples.
    """

    family = "filters"
    max_ulps = 1
    ulps_reason = ("scalar generated code uses the math module's sin, cos, asin and atan2, which may round "
                   "an ulp differently from numpy's")
    outputs = (Port("quaternion", shape=(4,), unit="1"), Port("angles", shape=(3,), unit="rad"))
    Params = _AttitudeEstimatorParams

    def input_ports(self):
        ports = (Port("gyro", shape=(3,)), Port("accel", shape=(3,)))
        return ports + (Port("field", shape=(3,)),) if self.params.use_magnetometer else ports

    def infer_shapes(self, in_shapes):
        for port, shape in zip(self.input_ports(), in_shapes):
            if shape is not None and tuple(shape) != (3,):
                raise ShapeError(f"{port.name} is a {shape_text(tuple(shape))}; expected a vector of 3", port.name)
        return [(4,), (3,)]

    def fallback_shapes(self):
        return [(4,), (3,)]

    def dstate_shape(self, p):
        return (7,)

    def initial_dstate(self, p):
        a = p.angles0
        return np.concatenate([quaternion_from_angles(a[:, 0], a[:, 1], a[:, 2]), np.zeros((p.batch_size, 3))],
                              axis=1)

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        h = np.asarray(p.field_world, dtype=float).reshape(n, 3)
        norm = np.hypot(h[:, 0], h[:, 1])
        if self.params.use_magnetometer and np.any(norm == 0.0):
            raise param_error("field_world", "field_world has no horizontal part in some batch instance, so it "
                              "gives no heading", "give its horizontal components, or set use_magnetometer: false")
        safe = np.where(norm > 0.0, norm, 1.0)
        # two (N,) params, not a tuple, so that a trace sees them as batch columns
        p.h0x, p.h0y = h[:, 0] / safe, h[:, 1] / safe
        return p

    def _step(self, u, xd, p):
        """The new state [q (4), b (3)] from the previous one and the inputs now."""
        q = _rotate(xd[:, 0:4], u[0] - xd[:, 4:7], p.Ts)          # predict to this sample
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        r = rotation_columns(w, x, y, z)
        up = (r[6], r[7], r[8])                                    # R^T e_z
        a, has_a = _unit((u[1][:, 0], u[1][:, 1], u[1][:, 2]))
        e = tuple(np.where(has_a, c, 0.0) for c in _cross(a, up))
        if self.params.use_magnetometer:
            f = u[2]
            along = f[:, 0] * up[0] + f[:, 1] * up[1] + f[:, 2] * up[2]
            m, has_m = _unit((f[:, 0] - along * up[0], f[:, 1] - along * up[1], f[:, 2] - along * up[2]))
            hx, hy = p.h0x, p.h0y
            est = (r[0] * hx + r[3] * hy, r[1] * hx + r[4] * hy, r[2] * hx + r[5] * hy)   # R^T h0
            e = tuple(ec + np.where(has_m, c, 0.0) for ec, c in zip(e, _cross(m, est)))
        err = np.stack(e, axis=1)
        bias = xd[:, 4:7] - (p.ki * p.Ts)[:, None] * err
        return np.concatenate([_rotate(q, p.kp[:, None] * err, p.Ts), bias], axis=1)

    def output(self, t, u, x, xd, p):
        s = self._step(u, xd, p)
        phi, theta, psi = angles_from_quaternion(s[:, 0], s[:, 1], s[:, 2], s[:, 3])
        return s[:, 0:4], np.stack([phi, theta, psi], axis=1)

    def update(self, t, u, x, xd, p):
        return self._step(u, xd, p)
