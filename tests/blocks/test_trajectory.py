"""Trajectory (#12 item 2): minimum-snap and minimum-jerk waypoint polynomials (hand values,
continuity, boundary conditions, optimality), the parametric figure-eight, circle and helix
(hand values), analytic derivatives against finite differences, heading, batches, errors."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial import polynomial as P
from pydantic import ValidationError
from scipy.linalg import null_space

from blockrun.blocks.trajectory import ORDERS, min_derivative_coefficients
from blockrun.engine import DiagramError, Simulation, compile, load_text
from blockrun.engine.backends.fused import FusedSimulation
from blockrun.engine.testing import BlockUnderTest

WAYPOINTS = {"kind": "waypoints", "times": [0.0, 1.0, 2.5, 4.0],
             "points": [[0.0, 0.0, 1.0], [1.0, 2.0, 1.5], [3.0, -1.0, 2.0], [0.0, 0.5, 1.0]]}
KINDS = [WAYPOINTS, dict(WAYPOINTS, minimize="jerk"),
         {"kind": "figure_eight", "radius": 2.0, "period": 4.0, "ramp": 3.0, "centre": [1.0, -1.0, 2.0]},
         {"kind": "circle", "radius": 1.5, "period": 6.0, "phase": 0.4},
         {"kind": "helix", "radius": 1.0, "period": 5.0, "height": 0.8, "ramp": 2.0}]


def trajectory(params):
    return BlockUnderTest("Trajectory", params)


def derivatives(coef, dur, d):
    """The d-th time derivative of every piece as polynomials in tau, (M, 3, n - d)."""
    out = coef.copy()
    for _ in range(d):
        out = np.stack([[P.polyder(c) for c in piece] for piece in out])
    return out / dur[:, None, None] ** d


def at(poly, tau):
    return np.array([P.polyval(tau, c) for c in poly])


# -- waypoints ---------------------------------------------------------------------------------


@pytest.mark.parametrize("minimize, shape", [
    ("jerk", [0, 0, 0, 10, -15, 6]),                  # 10 tau^3 - 15 tau^4 + 6 tau^5
    ("snap", [0, 0, 0, 0, 35, -84, 70, -20]),         # 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7
])
def test_one_piece_is_the_classic_rest_to_rest_polynomial(minimize, shape):
    coef = min_derivative_coefficients([2.0, 5.0], [[1.0, 0.0, -2.0], [4.0, 0.0, 2.0]], minimize)
    assert coef.shape == (1, 3, 2 * ORDERS[minimize])
    np.testing.assert_allclose(coef[0, 0], [1.0] + [3.0 * c for c in shape[1:]], atol=1e-9)
    np.testing.assert_allclose(coef[0, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(coef[0, 2], [-2.0] + [4.0 * c for c in shape[1:]], atol=1e-9)


@pytest.mark.parametrize("minimize", ["jerk", "snap"])
def test_waypoint_pieces_are_continuous_and_start_and_stop_at_rest(minimize):
    r = ORDERS[minimize]
    t, pts = np.array(WAYPOINTS["times"]), np.array(WAYPOINTS["points"])
    coef = min_derivative_coefficients(t, pts, minimize)
    dur = np.diff(t)
    for i in range(len(t) - 1):  # each piece passes its points
        np.testing.assert_allclose(at(coef[i], 0.0), pts[i], atol=1e-12)
        np.testing.assert_allclose(at(coef[i], 1.0), pts[i + 1], atol=1e-12)
    for d in range(1, 2 * r - 1):  # derivatives 1 .. 2r - 2 continuous at interior points
        dp = derivatives(coef, dur, d)
        for i in range(len(t) - 2):
            scale = max(1.0, np.abs(at(dp[i], 1.0)).max())
            np.testing.assert_allclose(at(dp[i], 1.0), at(dp[i + 1], 0.0), atol=1e-9 * scale)
    for d in range(1, r):  # at rest at both ends
        dp = derivatives(coef, dur, d)
        np.testing.assert_allclose(at(dp[0], 0.0), 0.0, atol=1e-9)
        np.testing.assert_allclose(at(dp[-1], 1.0), 0.0, atol=1e-9)
    # the degree is 2r - 1 and the 2r - 1'th derivative jumps at interior points (not a single polynomial)
    top = derivatives(coef, dur, 2 * r - 1)
    assert np.abs(at(top[0], 1.0) - at(top[1], 0.0)).max() > 1e-3


def _cost_matrix(dur, r, n):
    """Q with c' Q c = sum_i integral over piece i of (d^r p / dt^r)^2 dt, one axis."""
    m = len(dur)
    q = np.zeros((m * n, m * n))
    for i, T in enumerate(dur):
        for a in range(r, n):
            for b in range(r, n):
                fa, fb = math.perm(a, r), math.perm(b, r)
                # integral_0^1 tau^(a-r) tau^(b-r) dtau * T / T^(2r)
                q[i * n + a, i * n + b] = fa * fb / (a + b - 2 * r + 1) * T / T ** (2 * r)
    return q


def _constraints(dur, r, n):
    """Rows of what any finite-cost path through the points at rest must satisfy: positions,
    rest at the ends, continuity of derivatives 1 .. r - 1 (a jump below the r-th derivative
    makes the cost infinite). The optimum is free in the null space of these rows."""
    from blockrun.blocks.trajectory import _derivative_row
    m = len(dur)
    rows = []

    def row(pieces):
        out = np.zeros(m * n)
        for i, v in pieces:
            out[i * n:(i + 1) * n] += v
        rows.append(out)

    for i in range(m):
        row([(i, _derivative_row(0, n, 0.0, dur[i]))])
        row([(i, _derivative_row(0, n, 1.0, dur[i]))])
    for d in range(1, r):
        row([(0, _derivative_row(d, n, 0.0, dur[0]))])
        row([(m - 1, _derivative_row(d, n, 1.0, dur[-1]))])
        for i in range(m - 1):
            row([(i, _derivative_row(d, n, 1.0, dur[i])), (i + 1, -_derivative_row(d, n, 0.0, dur[i + 1]))])
    return np.array(rows)


@pytest.mark.parametrize("minimize", ["jerk", "snap"])
def test_waypoint_path_minimises_the_integral_of_the_squared_derivative(minimize):
    # every feasible variation (same points, at rest at the ends, no jump in derivatives
    # below the r-th) raises the cost: the gradient is zero and Q is positive on the variations
    r = ORDERS[minimize]
    n = 2 * r
    t = np.array(WAYPOINTS["times"])
    dur = np.diff(t)
    coef = min_derivative_coefficients(t, WAYPOINTS["points"], minimize)
    q = _cost_matrix(dur, r, n)
    free = null_space(_constraints(dur, r, n))
    assert free.shape[1] > 0
    rng = np.random.default_rng(7)
    for axis in range(3):
        c = coef[:, axis, :].reshape(-1)
        gradient = free.T @ (q @ c)
        assert np.abs(gradient).max() < 1e-8 * max(1.0, np.abs(q @ c).max())
        cost = c @ q @ c
        for _ in range(5):
            d = free @ rng.normal(size=free.shape[1])
            assert (c + 1e-3 * d) @ q @ (c + 1e-3 * d) > cost


def test_waypoint_block_holds_the_ends_and_passes_the_points():
    b = trajectory(WAYPOINTS)
    for t, point in zip(WAYPOINTS["times"], WAYPOINTS["points"]):
        np.testing.assert_allclose(b.output(t=t)[0], point, atol=1e-12)
    for t, point in [(-1.0, WAYPOINTS["points"][0]), (9.0, WAYPOINTS["points"][-1])]:
        pos, vel, acc, jerk, yaw, rate = b.output(t=t)
        np.testing.assert_allclose(pos, point)
        assert not vel.any() and not acc.any() and not jerk.any()
        assert yaw == 0.0 and rate == 0.0


# -- parametric kinds --------------------------------------------------------------------------


def test_figure_eight_hand_values_at_full_speed():
    a, b, T = 2.0, 0.5, 8.0
    w = 2 * math.pi / T
    tr = trajectory({"kind": "figure_eight", "radius": a, "width": b, "period": T, "centre": [1.0, 2.0, 3.0]})
    pos, vel, acc, jerk, yaw, rate = tr.output(t=T / 4)  # s = pi / 2: the tip of the +X lobe
    np.testing.assert_allclose(pos, [1.0 + a, 2.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(vel, [0.0, -2 * b * w, 0.0], atol=1e-12)
    np.testing.assert_allclose(acc, [-a * w * w, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(jerk, [0.0, 8 * b * w ** 3, 0.0], atol=1e-12)
    pos, vel, *_ = tr.output(t=0.0)  # the crossing, at the centre
    np.testing.assert_allclose(pos, [1.0, 2.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(vel, [a * w, 2 * b * w, 0.0], atol=1e-12)
    default = trajectory({"kind": "figure_eight", "radius": a, "period": T})
    np.testing.assert_allclose(default.output(t=T / 8)[0][1], a / 2, atol=1e-12)  # width = radius / 2


def test_circle_and_helix_hand_values():
    r, T, rise = 1.5, 6.0, 0.9
    w = 2 * math.pi / T
    pos, vel, acc, jerk, yaw, rate = trajectory({"kind": "circle", "radius": r, "period": T}).output(t=0.0)
    np.testing.assert_allclose(pos, [r, 0.0, 1.0])  # default centre (0, 0, 1)
    np.testing.assert_allclose(vel, [0.0, r * w, 0.0], atol=1e-12)
    np.testing.assert_allclose(acc, [-r * w * w, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(jerk, [0.0, -r * w ** 3, 0.0], atol=1e-12)
    helix = trajectory({"kind": "helix", "radius": r, "period": T, "height": rise, "centre": [0, 0, 0]})
    pos, vel, *_ = helix.output(t=2 * T)  # two turns: back above the start, 2 heights up
    np.testing.assert_allclose(pos, [r, 0.0, 2 * rise], atol=1e-12)
    np.testing.assert_allclose(vel, [0.0, r * w, rise / T], atol=1e-12)


def test_ramp_starts_at_rest_and_reaches_full_speed_smoothly():
    T, ramp = 4.0, 3.0
    w = 2 * math.pi / T
    tr = trajectory({"kind": "circle", "radius": 1.0, "period": T, "ramp": ramp})
    pos, vel, acc, *_ = tr.output(t=0.0)
    np.testing.assert_allclose(pos, [1.0, 0.0, 1.0])
    np.testing.assert_allclose(vel, 0.0, atol=1e-15)
    np.testing.assert_allclose(acc, 0.0, atol=1e-15)
    # at the end of the ramp s = w ramp / 2, speed w r, no tangential acceleration
    pos, vel, acc, *_ = tr.output(t=ramp)
    s = w * ramp / 2
    np.testing.assert_allclose(pos, [math.cos(s), math.sin(s), 1.0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(vel), w, rtol=1e-12)
    np.testing.assert_allclose(acc, [-w * w * math.cos(s), -w * w * math.sin(s), 0.0], atol=1e-12)
    before, after = tr.output(t=ramp - 1e-9), tr.output(t=ramp + 1e-9)
    for x, y in zip(before[:3], after[:3]):  # position, velocity, acceleration continuous
        np.testing.assert_allclose(x, y, atol=1e-7)


@pytest.mark.parametrize("params", KINDS, ids=lambda p: p["kind"] + "-" + p.get("minimize", ""))
def test_analytic_derivatives_match_finite_differences(params):
    tr = trajectory(dict(params, heading="velocity"))
    h = 1e-5
    for t in [0.3, 1.7, 2.2, 3.6]:
        lo, mid, hi = tr.output(t=t - h), tr.output(t=t), tr.output(t=t + h)
        for d in range(3):  # position -> velocity -> acceleration -> jerk
            fd = (hi[d] - lo[d]) / (2 * h)
            np.testing.assert_allclose(fd, mid[d + 1], atol=2e-5 * max(1.0, np.abs(mid[d + 1]).max()))
        dyaw = (np.unwrap([lo[4], hi[4]])[1] - np.unwrap([lo[4], hi[4]])[0]) / (2 * h)
        assert dyaw == pytest.approx(mid[5], abs=1e-5 * max(1.0, abs(mid[5])))
        assert mid[4] == pytest.approx(math.atan2(mid[1][1], mid[1][0]), abs=1e-12)


def test_heading_constant_and_waypoints_at_rest():
    pos, vel, acc, jerk, yaw, rate = trajectory({"kind": "circle", "yaw": 0.7}).output(t=1.0)
    assert yaw == 0.7 and rate == 0.0
    for minimize in ("snap", "jerk"):
        # at rest at the ends a waypoint path faces the way it leaves and arrives: the limit of
        # the direction of travel, so the yaw does not jump when it starts or stops moving
        tr = trajectory(dict(WAYPOINTS, heading="velocity", yaw=-0.3, minimize=minimize))
        vel = tr.output(t=0.5)[1]
        assert tr.output(t=0.5)[4] == pytest.approx(math.atan2(vel[1], vel[0]))
        for rest, near in [(-1.0, 1e-3), (0.0, 1e-3), (4.0, 4.0 - 1e-3), (9.0, 4.0 - 1e-3)]:
            assert tr.output(t=rest)[4] == pytest.approx(tr.output(t=near)[4], abs=1e-3)
            assert tr.output(t=rest)[5] == 0.0
        assert tr.output(t=0.0)[4] != pytest.approx(tr.output(t=4.0)[4], abs=0.1)
    climb = trajectory({"kind": "waypoints", "times": [0, 1], "points": [[0, 0, 0], [0, 0, 1]],
                        "heading": "velocity", "yaw": -0.3})
    assert climb.output(t=0.0)[4] == -0.3 and climb.output(t=0.5)[4] == -0.3  # vertical: the yaw param
    # a circle faces its tangent even at rest, during the ramp
    circle = trajectory({"kind": "circle", "heading": "velocity", "ramp": 2.0})
    assert circle.output(t=0.0)[4] == pytest.approx(math.pi / 2)


def test_batch_of_instances_equals_separate_runs():
    BlockUnderTest.batch_invariant("Trajectory", [
        {"kind": "figure_eight", "radius": 1.0, "period": 3.0, "ramp": 1.0, "width": 1.0},
        {"kind": "figure_eight", "radius": 2.0, "period": 5.0, "ramp": 0.0, "width": 0.4},
        {"kind": "figure_eight", "radius": 3.0, "period": 4.0, "ramp": 9.0, "phase": 1.0, "width": 2.0}],
        inputs=[[], [], []], t=2.0)
    BlockUnderTest.batch_invariant("Trajectory", [
        dict(WAYPOINTS), dict(WAYPOINTS, times=[0.0, 0.5, 3.0, 3.5]),
        dict(WAYPOINTS, points=[[1, 1, 1], [2, 2, 2], [0, 0, 0], [5, 5, 5]])],
        inputs=[[], [], []], t=1.2)


@pytest.mark.parametrize("params, message", [
    ({}, "kind"),
    ({"kind": "spiral"}, "kind"),
    ({"kind": "waypoints", "times": [0, 1]}, "needs points"),
    ({"kind": "waypoints", "points": [[0, 0, 0], [1, 1, 1]]}, "needs times"),
    ({"kind": "waypoints", "times": [0], "points": [[0, 0, 0]]}, "at least 2"),
    ({"kind": "waypoints", "times": [0, 2, 1], "points": [[0, 0, 0]] * 3}, "strictly increasing"),
    ({"kind": "waypoints", "times": [0, 1], "points": [[0, 0, 0]]}, "one row per time"),
    ({"kind": "waypoints", "times": [0, 1], "points": [[0, 0], [1, 1]]}, r"points\[0\] has 2 values"),
    ({"kind": "waypoints", "times": [0, 1], "points": [[0, 0, 0]] * 2, "minimize": "crackle"}, "minimize"),
    ({"kind": "waypoints", "times": [0, 1], "points": [[0, 0, 0]] * 2, "radius": 2.0}, "radius is not used"),
    ({"kind": "circle", "times": [0, 1]}, "times is not used"),
    ({"kind": "circle", "width": 1.0}, "'figure_eight' only"),
    ({"kind": "figure_eight", "height": 1.0}, "'helix' only"),
    ({"kind": "circle", "period": 0.0}, "> 0"),
    ({"kind": "circle", "radius": -1.0}, "> 0"),
    ({"kind": "circle", "ramp": -1.0}, ">= 0"),
    ({"kind": "circle", "centre": [0, 0]}, "vector of 3"),
    ({"kind": "circle", "heading": "north"}, "heading"),
])
def test_bad_params_are_refused_with_a_reason(params, message):
    with pytest.raises(ValidationError, match=message):
        trajectory(params)


DIAGRAM = """\
blockrun: 1
params: {T: 4.0}
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  ref: {type: Trajectory, kind: helix, radius: 2.0, period: T, height: 1.0, heading: velocity}
  speed: {type: Norm, inputs: [ref.velocity]}
record: [ref.position, speed, ref.yaw]
"""


def test_in_a_diagram_and_a_located_error():
    rec = Simulation(compile(load_text(DIAGRAM))).run()
    w = 2 * math.pi / 4.0
    np.testing.assert_allclose(rec["speed"], math.hypot(2.0 * w, 1.0 / 4.0), rtol=1e-12)
    np.testing.assert_allclose(rec["ref.position"][-1], [2 * math.cos(w), 2 * math.sin(w), 1 + 1.0 / 4.0], atol=1e-12)
    with pytest.raises(DiagramError, match="height is used by kind 'helix' only") as err:
        compile(load_text(DIAGRAM.replace("kind: helix", "kind: circle")))
    assert err.value.loc.line == 5


def test_fused_backend_equals_the_interpreter():
    text = DIAGRAM.replace("record: [ref.position, speed, ref.yaw]",
                           "record: [ref.position, ref.velocity, ref.acceleration, ref.jerk, ref.yaw, ref.yaw_rate]")
    for kind in ("kind: helix", "kind: waypoints, times: [0, 0.5, 1], points: [[0, 0, 0], [1, 2, 0], [0, 1, 1]]"):
        body = text.replace("kind: helix, radius: 2.0, period: T, height: 1.0", kind)
        ref = Simulation(compile(load_text(body))).run()
        fused = FusedSimulation(compile(load_text(body))).run()
        for name in ("ref.position", "ref.velocity", "ref.acceleration", "ref.jerk", "ref.yaw", "ref.yaw_rate"):
            # the block's declared max_ulps: the C library's atan2, sin, cos against numpy's
            np.testing.assert_array_max_ulp(fused[name], ref[name], maxulp=1)
