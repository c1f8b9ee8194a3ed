"""QuadcopterRigidBody (#12 item 1) against hand-computed and analytic values: hover, attitude at
any angle, Euler's equations, the rotors' gyroscopic torque, conservation laws at fourth order,
a drop with drag, the ground plane (rest, take-off, landing)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from blockrun.blocks.rigidbody import (IR_DEFAULT, QuadcopterRigidBody, angles_from_quaternion,
                                       quaternion_from_angles)
from blockrun.engine import Simulation, compile, load_text
from blockrun.engine.testing import BlockUnderTest

# Table 1 (as tests/blocks/test_quadcopter.py)
M, G, K, B, LX, LY = 5.0, 9.8, 1.9851e-4, 7.436e-6, 0.2, 0.25
OMEGA_HOVER = math.sqrt(M * G / (4 * K))  # 4 k Omega^2 = m g
HOVER = [OMEGA_HOVER, -OMEGA_HOVER, OMEGA_HOVER, -OMEGA_HOVER]


def body(**params):
    return BlockUnderTest(QuadcopterRigidBody, in_shapes=[(4,)], **params)


def state(pos=(0, 0, 0), vel=(0, 0, 0), ang=(0, 0, 0), rates=(0, 0, 0)):
    q = quaternion_from_angles(*(np.array([a]) for a in ang))[0]
    return np.array([*pos, *vel, *q, *rates], dtype=float)


def test_default_rotor_inertia_is_eq_8s_motor_inertia():
    # I_m = Ms tc / Omega_idle = 200 * 0.1 / (3246 * 2 pi / 60) = 0.058837... kg m^2 (Table 1)
    assert IR_DEFAULT == pytest.approx(20.0 / 339.9203251184156, rel=1e-15)
    assert IR_DEFAULT == pytest.approx(0.0588, abs=5e-5)


@pytest.mark.parametrize("ang", [(0.3, -0.2, 1.0), (2.5, 1.2, -3.0), (-1.5, -0.4, 0.1)])
def test_angles_round_trip_through_the_quaternion_at_any_angle(ang):
    b = body(angles0=list(ang))
    out = b.output(HOVER)
    q = out[3]
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(out[2], ang, atol=1e-14)


def test_hover_is_an_equilibrium_and_the_accelerometer_reads_g_up():
    b = body(position0=[1.0, 2.0, 3.0])
    np.testing.assert_allclose(b.derivative(HOVER), np.zeros(13), atol=1e-13)
    np.testing.assert_allclose(b.output(HOVER)[5], [0.0, 0.0, G], rtol=1e-14)


def test_thrust_at_ninety_degrees_of_roll_points_along_minus_y():
    # R = Rx(pi/2) maps Z_B to (0, -1, 0): thrust T = m g pushes along -Y; gravity still pulls -Z
    b = body(kd=0.0, angles0=[math.pi / 2, 0.0, 0.0])
    dx = b.derivative(HOVER)
    np.testing.assert_allclose(dx[3:6], [0.0, -G, -G], atol=1e-13)
    np.testing.assert_allclose(b.output(HOVER)[5], [0.0, 0.0, G], atol=1e-13)  # body frame: along Z_B


def test_a_yaw_rate_at_ninety_degrees_of_roll_turns_theta():
    # ZYX kinematics at phi = pi/2, theta = 0 with body rates (0, 0, r): phi' = 0, theta' = -r, psi' = 0;
    # the small-angle model (eta' = omega_B) would say psi' = r
    r, h = 0.7, 1e-7
    b = body(angles0=[math.pi / 2, 0.0, 0.0], rates0=[0.0, 0.0, r])
    x0 = b.initial_state()
    q1 = x0[6:10] + h * b.derivative(HOVER)[6:10]
    q1 /= np.linalg.norm(q1)
    a0 = np.array(angles_from_quaternion(*x0[6:10]))
    a1 = np.array(angles_from_quaternion(*q1))
    np.testing.assert_allclose((a1 - a0) / h, [0.0, -r, 0.0], atol=1e-6)


def test_eulers_equations_couple_the_body_rates():
    # I = diag(1, 2, 3), omega_B = (1, 2, 3), no torque: I w' = -w x I w = -(1,2,3) x (1,4,9) = -(6, -6, 2)
    b = body(Ix=1.0, Iy=2.0, Iz=3.0, rates0=[1.0, 2.0, 3.0])
    dw = b.derivative([0.0, 0.0, 0.0, 0.0])[10:13]
    np.testing.assert_allclose(dw, [-6.0, 3.0, -2.0 / 3.0], rtol=1e-15)


def test_the_rotors_gyroscopic_torque_tilts_a_rolling_body():
    # all four rotors at +100 rad/s: h = Ir * 400 along Z_B; with omega_B = (p, 0, 0), -w x h = (0, p h, 0)
    ir, p_rate = 0.01, 0.5
    spin = [100.0, 100.0, 100.0, 100.0]
    with_gyro = body(gyroscopic=1, Ir=ir, rates0=[p_rate, 0.0, 0.0]).derivative(spin)
    without = body(rates0=[p_rate, 0.0, 0.0]).derivative(spin)
    assert with_gyro[11] - without[11] == pytest.approx(p_rate * ir * 400.0 / 0.078, rel=1e-14)
    assert with_gyro[10] == without[10] and with_gyro[12] == without[12]


TORQUE_FREE = """
blockrun: 1
name: torque_free
simulation: {{t_end: 4.0, dt: {dt}, solver: rk4}}
blocks:
  w: {{type: Constant, value: [0, 0, 0, 0]}}
  q: {{type: QuadcopterRigidBody, g: 0, kd: 0, Ix: 0.05, Iy: 0.078, Iz: 0.1367,
      rates0: [1.0, 0.3, 2.0], angles0: [0.4, -0.3, 0.2], velocity0: [1, 2, 3], inputs: [w]}}
record:
  quat: q.quaternion
  rates: q.rates
  pos: q.position
"""
INERTIA = np.array([0.05, 0.078, 0.1367])


def _invariants(dt: float) -> tuple[float, float, float]:
    """Largest errors over 4 s in kinetic energy and world angular momentum, and the position's
    drift from x0 + v t at the end."""
    res = Simulation(compile(load_text(TORQUE_FREE.format(dt=dt)))).run()
    w = res["rates"]
    energy = 0.5 * np.sum(INERTIA * w * w, axis=1)
    momentum = []
    for q, rate in zip(res["quat"], w):
        wq, xq, yq, zq = q
        rot = np.array([[1 - 2 * (yq * yq + zq * zq), 2 * (xq * yq - wq * zq), 2 * (xq * zq + wq * yq)],
                        [2 * (xq * yq + wq * zq), 1 - 2 * (xq * xq + zq * zq), 2 * (yq * zq - wq * xq)],
                        [2 * (xq * zq - wq * yq), 2 * (yq * zq + wq * xq), 1 - 2 * (xq * xq + yq * yq)]])
        momentum.append(rot @ (INERTIA * rate))
    momentum = np.array(momentum)
    drift = np.abs(res["pos"][-1] - (np.array([0.0, 0.0, 0.0]) + np.array([1.0, 2.0, 3.0]) * 4.0)).max()
    return (float(np.abs(energy - energy[0]).max()), float(np.linalg.norm(momentum - momentum[0], axis=1).max()),
            drift)


def test_torque_free_tumbling_conserves_energy_and_momentum_at_fourth_order():
    coarse, fine = _invariants(0.02), _invariants(0.01)
    for what, e1, e2 in zip(("energy", "angular momentum"), coarse, fine):
        assert e1 < 1e-6, what
        assert 12.0 < e1 / e2 < 24.0, f"{what}: error ratio {e1 / e2:.1f} for dt halved, expected ~16"
    assert coarse[2] < 1e-12 and fine[2] < 1e-12  # straight flight at constant velocity


DROP = """
blockrun: 1
name: drop
simulation: {t_end: 3.0, dt: 1.0e-2, solver: rk4}
blocks:
  w: {type: Constant, value: [0, 0, 0, 0]}
  q: {type: QuadcopterRigidBody, position0: [0, 0, 100], inputs: [w]}
record:
  pos: q.position
  vel: q.velocity
  sf: q.specific_force
"""


def test_a_drop_with_quadratic_drag_follows_tanh():
    # m v' = -m g + kd v^2 (falling): v(t) = -vt tanh(g t / vt), z = 100 - (vt^2 / g) ln cosh(g t / vt)
    res = Simulation(compile(load_text(DROP))).run()
    vt = math.sqrt(M * G / 0.1536)
    t = res.time
    np.testing.assert_allclose(res["vel"][:, 2], -vt * np.tanh(G * t / vt), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res["pos"][:, 2], 100.0 - vt * vt / G * np.log(np.cosh(G * t / vt)), rtol=1e-11)
    # an accelerometer in free fall feels only the drag: (kd v^2 / m) up, in the (level) body frame
    np.testing.assert_allclose(res["sf"][:, 2], 0.1536 * res["vel"][:, 2] ** 2 / M, rtol=1e-12, atol=1e-15)


GROUND = """
blockrun: 1
name: ground
simulation: {t_end: 3.0, dt: 5.0e-3, solver: rk4}
blocks:
  w: {type: Step, time: 1.0, before: [280, -280, 280, -280], after: [150, -150, 150, -150]}
  q: {type: QuadcopterRigidBody, ground: 1, inputs: [w]}
record:
  pos: q.position
  vel: q.velocity
  sf: q.specific_force
"""


def test_ground_rest_take_off_and_landing_without_bounce():
    res = Simulation(compile(load_text(GROUND))).run()
    z, vz, t = res["pos"][:, 2], res["vel"][:, 2], res.time
    assert z.min() == 0.0, "never below the plane at a recorded step"
    assert z[t < 1.0][1:].min() > 0.0, "thrust above the weight lifts off at once"
    touch = np.argmax((t > 1.0) & (z == 0.0))
    assert 2.0 < t[touch] < 2.5, "falls back and lands (at about 2.15 s by hand)"
    after = slice(touch, None)
    assert np.all(z[after] == 0.0) and np.all(vz[after] == 0.0), "lands and stays: no bounce"
    assert np.all(res["vel"][after] == 0.0)
    np.testing.assert_allclose(res["sf"][after], np.tile([0.0, 0.0, G], (len(t) - touch, 1)), atol=1e-15)


def test_resting_with_idle_rotors_stays_on_the_ground():
    text = GROUND.replace("before: [280, -280, 280, -280]", "before: [150, -150, 150, -150]")
    res = Simulation(compile(load_text(text))).run()
    assert np.all(res["pos"] == 0.0) and np.all(res["vel"] == 0.0)


def test_at_small_angles_it_flies_figure_4_like_the_small_angle_model():
    """quad_fl with QuadcopterDynamics swapped for QuadcopterRigidBody, same controller and script.

    The two plants share eq. (3), eq. (5) and the thrust direction; they differ only in the
    kinematics: eta' = omega_B (eq. 2) against eta' = W(eta) omega_B, whose difference W - I has
    terms of order |theta| |omega| and (1 - cos phi) |r| + |sin phi| |q|. In Figure 4 theta stays
    under 0.005 rad and the yaw turn is flown level, so those terms stay small and the closed loop
    absorbs them: we allow 5e-3 rad on the angles, 0.05 m on x and y (0.2 % of the 23 m flown)
    and 1e-6 m on z (altitude is held by the same thrust law; measured: 2.7e-2 m, 2.6e-3 rad, 8e-9 m)."""
    from pathlib import Path

    from blockrun.engine import load
    from blockrun.engine.backends.fused import FusedSimulation
    root = Path(__file__).resolve().parents[2] / "diagrams"
    text = (root / "quad_fl.yaml").read_text()
    small = FusedSimulation(compile(load(str(root / "quad_fl.yaml")))).run()
    rigid = FusedSimulation(compile(load_text(text.replace("type: QuadcopterDynamics", "type: QuadcopterRigidBody"),
                                              "quad_fl_rigid.yaml", base_dir=root))).run()
    assert np.abs(small["phi"]).max() > 0.5, "the flight banks to about 33 degrees"
    for name in ("phi", "theta", "psi"):
        assert np.abs(small[name] - rigid[name]).max() < 5e-3, name
    for name in ("x", "y"):
        assert np.abs(small[name] - rigid[name]).max() < 0.05, name
    assert np.abs(small["z"] - rigid["z"]).max() < 1e-6
