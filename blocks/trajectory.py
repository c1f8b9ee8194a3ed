"""Trajectory: a reference path for a tracking controller, with its analytic derivatives.

Four kinds: ``waypoints`` (a piecewise polynomial through given points at given times that
minimises the integral of the squared snap, or of the squared jerk) and the parametric
``figure_eight``, ``circle`` and ``helix``. Outputs are world-frame position, velocity,
acceleration and jerk (Z up, as `QuadcopterRigidBody`), and a yaw reference with its rate.
"""
from __future__ import annotations

import math
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from blockrun.engine import Block, Bounds, Length, Matrix, ParamsModel, Port, Scalar, Vector, register
from blockrun.engine.model.params import field_error

from .quadcopter import _non_negative, _positive
from .sources import check_increasing

#: The derivative whose squared integral a waypoint path minimises, by name: 3 jerk, 4 snap.
ORDERS = {"jerk": 3, "snap": 4}
#: Below this horizontal speed [m/s] a waypoint path is at rest: its heading is the rest heading.
REST_SPEED = 1e-6
#: Params of the parametric kinds and of the waypoint kind (each refused by the other).
_PARAMETRIC = ("centre", "radius", "width", "period", "height", "phase", "ramp")
_WAYPOINT = ("times", "points", "minimize")


class _TrajectoryParams(ParamsModel):
    kind: Literal["waypoints", "figure_eight", "circle", "helix"] = Field(
        ..., description="'waypoints' (times and points), or the parametric 'figure_eight', 'circle', 'helix'")
    # waypoints
    times: Optional[Annotated[Vector, Bounds()]] = Field(
        None, description="waypoints: the times the path passes its points, strictly increasing, >= 2 [s]")
    points: Optional[Annotated[Matrix, Bounds()]] = Field(
        None, description="waypoints: one point (x, y, z) per time [m]")
    minimize: Literal["snap", "jerk"] = Field(
        "snap", description="waypoints: minimise the integral of the squared 'snap' (degree-7 pieces) "
                            "or 'jerk' (degree-5 pieces)")
    # parametric
    centre: Annotated[Vector, Length(3), Bounds()] = Field(
        [0.0, 0.0, 1.0], description="centre of the figure-eight or circle, start of the helix's axis [m]")
    radius: _positive("m") = Field(
        1.0, description="circle and helix radius; figure-eight half-length along X [m]")
    width: Optional[_positive("m")] = Field(
        None, description="figure-eight half-width along Y; default radius / 2 [m]")
    period: _positive("s") = Field(10.0, description="time of one lap (one turn) at full speed [s]")
    height: Annotated[Scalar, Bounds()] = Field(0.0, description="helix: rise per turn [m]")
    phase: Annotated[Scalar, Bounds()] = Field(0.0, description="path parameter at t = 0 [rad]")
    ramp: _non_negative("s") = Field(
        0.0, description="time to reach full speed from rest (smoothstep speed profile); 0: full speed from t = 0 [s]")
    # heading
    heading: Literal["constant", "velocity"] = Field(
        "constant", description="yaw: 'constant' (the yaw param) or 'velocity' (facing the direction of travel)")
    yaw: Annotated[Scalar, Bounds()] = Field(
        0.0, description="the constant yaw; with heading 'velocity', the yaw of a waypoint path that "
                         "starts or stops vertically [rad]")

    @model_validator(mode="after")
    def _check(self):
        given = self.model_fields_set
        waypoints = self.kind == "waypoints"
        for name in _PARAMETRIC if waypoints else _WAYPOINT:
            if name in given:
                used = "the parametric kinds" if waypoints else "kind 'waypoints'"
                raise field_error(self, name, f"{name} is not used by kind '{self.kind}' (only by {used})",
                                  "remove it, or choose the kind that reads it")
        if self.kind != "helix" and "height" in given:
            raise field_error(self, "height", f"height is used by kind 'helix' only, not '{self.kind}'")
        if self.kind != "figure_eight" and "width" in given:
            raise field_error(self, "width", f"width is used by kind 'figure_eight' only, not '{self.kind}'")
        if waypoints:
            self._check_waypoints()
        return self

    def _check_waypoints(self) -> None:
        times, points = self.times, self.points
        if times is None or points is None:
            missing = "times" if times is None else "points"
            raise field_error(self, missing, f"kind 'waypoints' needs {missing}",
                              "give times: [t0, t1, ...] and points: [[x0, y0, z0], [x1, y1, z1], ...]")
        if len(times) < 2:
            raise field_error(self, "times", f"times needs at least 2 entries, got {len(times)}")
        check_increasing(self, "times", times)
        if len(points) != len(times):
            raise field_error(self, "points", f"points needs one row per time: {len(times)} times but "
                                              f"{len(points)} rows")
        for i, row in enumerate(points):
            if len(row) != 3:
                raise field_error(self, "points", f"points[{i}] has {len(row)} values; each point is (x, y, z)")


# -- minimum-derivative waypoint polynomials -------------------------------------------------------


def _derivative_row(order: int, n_coef: int, tau: float, duration: float) -> np.ndarray:
    """Row r with ``r @ c`` = the `order`-th time derivative of ``sum_k c_k tau^k`` at `tau`,
    for a piece of length `duration` [s] (tau = (t - t_i) / duration)."""
    row = np.zeros(n_coef)
    for k in range(order, n_coef):
        row[k] = math.perm(k, order) * tau ** (k - order) / duration ** order
    return row


def min_derivative_coefficients(times, points, minimize: str = "snap") -> np.ndarray:
    """Coefficients ``c[i, axis, k]`` of the pieces ``p_i(tau) = sum_k c_k tau^k``, tau in [0, 1].

    Minimising the integral of the squared r-th derivative (r = 4, snap; r = 3, jerk) through
    fixed points at fixed times gives pieces of degree 2r - 1 (the Euler-Lagrange equation
    p^(2r) = 0) whose derivatives 1 .. 2r - 2 are continuous at every interior point (the
    natural conditions), with derivatives 1 .. r - 1 zero at both ends (start and stop at
    rest). With M pieces that is 2rM linear equations for 2rM coefficients, solved per axis.
    `times` (K,), `points` (K, 3) -> (K - 1, 3, 2r).
    """
    t = np.asarray(times, dtype=float)
    pts = np.asarray(points, dtype=float)
    r = ORDERS[minimize]
    n = 2 * r
    m = len(t) - 1
    dur = np.diff(t)
    a = np.zeros((n * m, n * m))
    b = np.zeros((n * m, 3))
    row = 0

    def put(piece: int, coefs: np.ndarray, rhs=0.0) -> None:
        nonlocal row
        a[row, piece * n:(piece + 1) * n] = coefs
        b[row] = rhs
        row += 1

    for i in range(m):  # each piece passes its two points
        put(i, _derivative_row(0, n, 0.0, dur[i]), pts[i])
        put(i, _derivative_row(0, n, 1.0, dur[i]), pts[i + 1])
    for d in range(1, r):  # at rest at both ends
        put(0, _derivative_row(d, n, 0.0, dur[0]))
        put(m - 1, _derivative_row(d, n, 1.0, dur[-1]))
    for i in range(m - 1):  # continuity of derivatives 1 .. 2r - 2 at the interior points
        for d in range(1, 2 * r - 1):
            a[row, i * n:(i + 1) * n] = _derivative_row(d, n, 1.0, dur[i])
            a[row, (i + 1) * n:(i + 2) * n] = -_derivative_row(d, n, 0.0, dur[i + 1])
            row += 1
    coef = np.linalg.solve(a, b)  # (M n, 3)
    return coef.reshape(m, n, 3).transpose(0, 2, 1)


def _derivative_tables(coef: np.ndarray, dur: np.ndarray, orders: int = 4) -> np.ndarray:
    """Coefficients of the time derivatives 0 .. orders-1 of each piece, in powers of tau:
    (M, 3, n) -> (orders, M, 3, n), entry [d, i, :, k] multiplying tau^k."""
    m, _, n = coef.shape
    out = np.zeros((orders, m, 3, n))
    for d in range(orders):
        for k in range(d, n):
            out[d, :, :, k - d] = coef[:, :, k] * math.perm(k, d) / dur[:, None] ** d
    return out


# -- parametric paths --------------------------------------------------------------------------


def _phase(t: float, p) -> tuple:
    """Path parameter s(t) and its derivatives s', s'', s''' (N,) for a smoothstep speed ramp.

    The speed of the parameter rises as s' = w (3 u^2 - 2 u^3), u = t / ramp, from 0 to
    w = 2 pi / period over `ramp` seconds, then stays at w; so s = phase + w ramp (u^3 - u^4 / 2)
    during the ramp and phase + w (t - ramp / 2) after it.
    """
    w = 2.0 * np.pi / p.period
    ramping = (p.ramp > 0.0) & (t < p.ramp)
    span = np.where(p.ramp > 0.0, p.ramp, 1.0)
    u = np.clip(t / span, 0.0, 1.0)
    s = np.where(ramping, w * span * (u ** 3 - 0.5 * u ** 4), w * (t - 0.5 * p.ramp))
    ds = np.where(ramping, w * (3.0 * u ** 2 - 2.0 * u ** 3), w)
    dds = np.where(ramping, w * (6.0 * u - 6.0 * u ** 2) / span, 0.0)
    ddds = np.where(ramping, w * (6.0 - 12.0 * u) / (span * span), 0.0)
    return p.phase + s, ds, dds, ddds


def _shape(kind: str, s, p) -> tuple:
    """The path point and its derivatives with respect to the parameter s: four (N, 3) arrays."""
    c, sn, cs = p.centre, np.sin(s), np.cos(s)
    zero = np.zeros_like(s)
    if kind == "figure_eight":  # x = a sin s, y = b sin 2s: two lobes along X, crossing at the centre
        a, b = p.radius, p.width
        s2, c2 = np.sin(2.0 * s), np.cos(2.0 * s)
        f = [np.stack([a * sn, b * s2, zero], axis=1), np.stack([a * cs, 2.0 * b * c2, zero], axis=1),
             np.stack([-a * sn, -4.0 * b * s2, zero], axis=1), np.stack([-a * cs, -8.0 * b * c2, zero], axis=1)]
    else:  # circle, and helix rising `height` per turn
        r = p.radius
        rise = p.height / (2.0 * np.pi) if kind == "helix" else zero
        f = [np.stack([r * cs, r * sn, rise * s], axis=1), np.stack([-r * sn, r * cs, rise + zero], axis=1),
             np.stack([-r * cs, -r * sn, zero], axis=1), np.stack([r * sn, -r * cs, zero], axis=1)]
    f[0] = f[0] + c
    return tuple(f)


def _heading(dx, dy, ddx, ddy, rate_scale, rest_yaw, fallback):
    """Yaw facing the horizontal direction (dx, dy) and its rate (N,) each.

    yaw = atan2(dy, dx); yaw' = rate_scale (dx ddy - dy ddx) / (dx^2 + dy^2), where (ddx, ddy)
    is the derivative of (dx, dy) divided by rate_scale; where `fallback` is True, `rest_yaw`
    and a zero rate (`fallback` None: nowhere)."""
    sq = dx * dx + dy * dy
    if fallback is None:  # a parametric path's tangent is never horizontally zero
        return np.arctan2(dy, dx), rate_scale * (dx * ddy - dy * ddx) / sq
    safe = np.where(fallback, 1.0, sq)
    yaw = np.where(fallback, rest_yaw, np.arctan2(dy, dx))
    rate = np.where(fallback, 0.0, rate_scale * (dx * ddy - dy * ddx) / safe)
    return yaw, rate


@register
class Trajectory(Block):
    """A reference trajectory: position, velocity, acceleration and jerk, analytic, and a yaw.

    ``waypoints``: times t_0 < ... < t_K and points P_0 ... P_K; piece i is
    ``p(t) = sum_k c_ik tau^k``, ``tau = (t - t_i) / (t_{i+1} - t_i)``, minimising the integral
    of the squared snap (``minimize: snap``, degree 7, derivatives 1-6 continuous at interior
    points) or jerk (``minimize: jerk``, degree 5, derivatives 1-4 continuous); it starts and
    stops at rest (velocity, acceleration and, for snap, jerk zero at t_0 and t_K) and holds
    P_0 before t_0 and P_K after t_K. Parametric kinds, with s(t) the path parameter
    (``s = phase + 2 pi t / period`` after a smoothstep speed ramp of ``ramp`` seconds, so
    ``s' = 2 pi / period`` at full speed) and c = ``centre``:
        figure_eight: p = c + (a sin s, b sin 2s, 0), a = radius, b = width (default a / 2)
        circle:       p = c + (r cos s, r sin s, 0), r = radius
        helix:        p = c + (r cos s, r sin s, height s / (2 pi))
    and v = p_s s', a = p_ss s'^2 + p_s s'', j = p_sss s'^3 + 3 p_ss s' s'' + p_s s'''.
    Yaw: ``heading: constant`` gives ``yaw = yaw`` (the param), rate 0; ``heading: velocity``
    faces the direction of travel, ``yaw = atan2(vy, vx)`` in (-pi, pi] (the path's tangent
    for parametric kinds, defined during the ramp too), ``yaw_rate = (vx ay - vy ax) /
    (vx^2 + vy^2)``; a waypoint path at rest (horizontal speed < 1e-6 m/s) faces the way it
    leaves P_0 (in the first half of its time span) or arrives at P_K (in the second), the
    limit of the direction of travel, or the yaw param where that is vertical.

    A ``waypoints`` path is evaluated through this numpy method by generated code (its piece is
    looked up per instance); the parametric kinds are traced.
    Ports: none in -> ``position`` (vector of 3 [m]), ``velocity`` (vector of 3 [m/s]),
    ``acceleration`` (vector of 3 [m/s^2]), ``jerk`` (vector of 3 [m/s^3]), ``yaw`` (scalar
    [rad]), ``yaw_rate`` (scalar [rad/s]); world frame, Z up.
    """

    example = {"kind": "figure_eight"}
    max_ulps = 1
    ulps_reason = ("scalar code calls the C library's atan2, sin and cos (the math module, numba), numpy "
                   "its own SIMD versions: the two may round differently by an ulp")

    family = "sources"
    outputs = (Port("position", shape=(3,), unit="m"), Port("velocity", shape=(3,), unit="m/s"),
               Port("acceleration", shape=(3,), unit="m/s^2"), Port("jerk", shape=(3,), unit="m/s^3"),
               Port("yaw", shape=(), unit="rad"), Port("yaw_rate", shape=(), unit="rad/s"))
    Params = _TrajectoryParams

    def untraced_reason(self, p):
        if self.params.kind == "waypoints":
            return "a table search: the polynomial piece that holds t is looked up per instance"
        return ""

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        if self.params.kind == "waypoints":
            coefs = np.stack([min_derivative_coefficients(p.times[i], p.points[i], self.params.minimize)
                              for i in range(n)])  # (N, M pieces, 3, n coefficients)
            p.tables = np.stack([_derivative_tables(coefs[i], np.diff(p.times[i])) for i in range(n)],
                                axis=1)  # (4 orders, N, M, 3, n)
            p.rows = np.arange(n)
            p.powers = np.arange(p.tables.shape[-1])
            p.yaw_start, p.yaw_end = self._rest_headings(coefs, p.yaw)
        elif self.params.kind == "figure_eight" and p.width is None:
            p.width = 0.5 * p.radius
        return p

    def _rest_headings(self, coefs, yaw):
        """Yaw at rest at the start and at the end of each waypoint path (N,) each: the limit of
        the direction of travel. Derivatives 1 .. r - 1 vanish there, so leaving t_0 the velocity
        points along p^(r)(t_0) and arriving at t_K along (-1)^(r - 1) p^(r)(t_K); where that is
        vertical (or zero), the yaw param."""
        r = ORDERS[self.params.minimize]
        out = []
        for piece, sign, tau in ((0, 1.0, 0.0), (-1, (-1.0) ** (r - 1), 1.0)):
            row = _derivative_row(r, coefs.shape[-1], tau, 1.0)  # the time scale does not turn a direction
            d = sign * np.sum(coefs[:, piece] * row, axis=2)  # (N, 3)
            flat = np.hypot(d[:, 0], d[:, 1]) <= 1e-12 * np.maximum(1.0, np.abs(d).max(axis=1))
            out.append(np.where(flat, yaw, np.arctan2(d[:, 1], d[:, 0])))
        return out

    def output(self, t, u, x, xd, p):
        if self.params.kind == "waypoints":
            pos, vel, acc, jerk = self._waypoints(t, p)
            fallback = vel[:, 0] * vel[:, 0] + vel[:, 1] * vel[:, 1] < REST_SPEED * REST_SPEED
            mid = 0.5 * (p.times[:, 0] + p.times[:, -1])
            rest = np.where(t < mid, p.yaw_start, p.yaw_end)
            yaw, rate = _heading(vel[:, 0], vel[:, 1], acc[:, 0], acc[:, 1], 1.0, rest, fallback)
        else:
            s, ds, dds, ddds = _phase(t, p)
            f0, f1, f2, f3 = _shape(self.params.kind, s, p)
            w1, w2, w3 = ds[:, None], dds[:, None], ddds[:, None]
            pos = f0
            vel = f1 * w1
            acc = f2 * w1 * w1 + f1 * w2
            jerk = f3 * w1 * w1 * w1 + 3.0 * f2 * w1 * w2 + f1 * w3
            yaw, rate = _heading(f1[:, 0], f1[:, 1], f2[:, 0], f2[:, 1], ds, p.yaw, None)
        if self.params.heading == "constant":
            yaw, rate = p.yaw + np.zeros_like(yaw), np.zeros_like(rate)
        return pos, vel, acc, jerk, yaw, rate

    def _waypoints(self, t, p):
        times = p.times  # (N, K)
        last = times.shape[1] - 2  # index of the last piece
        k = np.clip(np.sum(times[:, 1:] <= t, axis=1), 0, last)  # the piece holding t (clamped)
        t0, t1 = times[p.rows, k], times[p.rows, k + 1]
        tau = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        moving = (t >= times[:, 0]) & (t <= times[:, -1])
        powers = tau[:, None] ** p.powers  # (N, n)
        out = []
        for d in range(4):
            value = np.sum(p.tables[d, p.rows, k] * powers[:, None, :], axis=2)  # (N, 3)
            out.append(value if d == 0 else np.where(moving[:, None], value, 0.0))
        return tuple(out)
