"""Quadcopter blocks against hand-computed values: RotorForces (eq. 3), QuadcopterDynamics
(eq. 7), ElectricMotor (eq. 8), and two small diagrams run by the engine (hover, motor step)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from blockrun.blocks.quadcopter import ElectricMotor, QuadcopterDynamics, RotorForces, motor_inertia
from blockrun.engine import ShapeError, Simulation, compile, load_text
from blockrun.engine.testing import BlockUnderTest

# Table 1
M, G, IX, IY, IZ = 5.0, 9.8, 0.078, 0.078, 0.1367
K, B, LX, LY, KD = 1.9851e-4, 7.436e-6, 0.2, 0.25, 0.1536
# Omega_idle = 3246 rpm = 3246 * 2 pi / 60 rad/s (ERRATA 3)
OMEGA_IDLE = 339.9203251184156
# hover: 4 k Omega^2 = m g  ->  Omega^2 = 49 / 7.9404e-4 = 61709.737..., Omega = 248.414...
OMEGA_HOVER = 248.41444713363205
HOVER = [OMEGA_HOVER, -OMEGA_HOVER, OMEGA_HOVER, -OMEGA_HOVER]
U_HOVER = 0.7308019814557829  # 248.41444... / 339.92032...


def state(pos=(0, 0, 0), vel=(0, 0, 0), ang=(0, 0, 0), rates=(0, 0, 0)):
    return np.array([*pos, *vel, *ang, *rates], dtype=float)


def test_defaults_are_table_1():
    """The blocks' defaults are the paper's Table 1 (Omega_idle from 3246 rpm, ERRATA 3), the
    values the hand computations below start from."""
    d = QuadcopterDynamics.Params()
    assert (d.m, d.g, d.Ix, d.Iy, d.Iz, d.kd) == (M, G, IX, IY, IZ, KD)
    for p in (d, RotorForces.Params()):
        assert (p.k, p.b, p.lx, p.ly) == (K, B, LX, LY)
    motor = ElectricMotor.Params()
    assert math.isclose(motor.Omega_idle, OMEGA_IDLE, rel_tol=1e-15) and motor.tc == 0.1


# -- RotorForces --------------------------------------------------------------------------------

# rotor i alone at 100 rad/s (spinning its own way): Omega^2 = 1e4, so k Omega^2 = 1.9851 N,
# k ly Omega^2 = 0.496275 N m, k lx Omega^2 = 0.39702 N m, b Omega^2 = 0.07436 N m.
# Signs from the positions 1 (+lx,+ly), 2 (-lx,+ly), 3 (-lx,-ly), 4 (+lx,-ly):
# tau_phi = y F, tau_theta = -x F; tau_psi = -sgn(Omega) b Omega^2.
SINGLE_ROTOR = [
    ([100.0, 0, 0, 0], [+0.496275, -0.39702, -0.07436]),
    ([0, -100.0, 0, 0], [+0.496275, +0.39702, +0.07436]),
    ([0, 0, 100.0, 0], [-0.496275, +0.39702, -0.07436]),
    ([0, 0, 0, -100.0], [-0.496275, -0.39702, +0.07436]),
]


@pytest.mark.parametrize("omega, torques", SINGLE_ROTOR)
def test_rotor_forces_each_rotor_alone(omega, torques):
    b = BlockUnderTest(RotorForces, in_shapes=[(4,)])
    thrust, tau = b.output(omega)
    assert math.isclose(thrust, 1.9851, rel_tol=1e-12)
    np.testing.assert_allclose(tau, torques, rtol=1e-12)


def test_rotor_forces_reverse_spin_flips_only_the_yaw_torque():
    b = BlockUnderTest(RotorForces, in_shapes=[(4,)])
    thrust, tau = b.output([-100.0, 0, 0, 0])
    assert math.isclose(thrust, 1.9851, rel_tol=1e-12)
    np.testing.assert_allclose(tau, [0.496275, -0.39702, +0.07436], rtol=1e-12)


def test_rotor_forces_paper_form_of_yaw_torque():
    # with O1, O3 > 0 and O2, O4 < 0: tau_psi = b (-O1^2 + O2^2 - O3^2 + O4^2)
    b = BlockUnderTest(RotorForces, in_shapes=[(4,)], k=1.0, b=0.5, lx=1.0, ly=2.0)
    thrust, tau = b.output([1.0, -2.0, 3.0, -4.0])
    assert thrust == 30.0                   # 1 + 4 + 9 + 16
    np.testing.assert_allclose(tau, [2.0 * (1 + 4 - 9 - 16),   # -40
                                     1.0 * (-1 + 4 + 9 - 16),  # -4
                                     0.5 * (-1 + 4 - 9 + 16)])  # 5


def test_rotor_forces_hover():
    b = BlockUnderTest(RotorForces, in_shapes=[(4,)])
    thrust, tau = b.output(HOVER)
    assert math.isclose(thrust, 49.0, rel_tol=1e-14)
    np.testing.assert_array_equal(tau, [0.0, 0.0, 0.0])


def test_rotor_forces_batch_invariant():
    BlockUnderTest.batch_invariant(
        RotorForces, [{}, {"k": 2e-4, "lx": 0.3}, {"b": 1e-5, "ly": 0.1}],
        inputs=[[[100.0, -200.0, 300.0, -50.0]], [HOVER], [[-10.0, 20.0, 0.0, 400.0]]], in_shapes=[(4,)])


@pytest.mark.parametrize("shape", [(), (3,), (5,)])
def test_rotor_forces_needs_four_rotor_speeds(shape):
    with pytest.raises(ShapeError, match="vector of 4") as exc:
        BlockUnderTest(RotorForces, in_shapes=[shape])
    assert exc.value.port == "omega"


@pytest.mark.parametrize("bad", [{"k": 0.0}, {"k": -1e-4}, {"b": -1e-6}, {"lx": 0.0}, {"ly": -0.25},
                                 {"k": float("nan")}])
def test_rotor_forces_param_validation(bad):
    with pytest.raises(ValidationError):
        RotorForces.Params.model_validate(bad)


# -- QuadcopterDynamics ---------------------------------------------------------------------------


def test_dynamics_ports_and_initial_state():
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)], position0=[1, 2, 3], velocity0=[4, 5, 6],
                       angles0=[0.1, 0.2, 0.3], rates0=[0.4, 0.5, 0.6])
    assert b.block.input_ports()[0].feedthrough is False
    assert b.state_shape == (12,)
    assert b.out_shapes == [(3,), (3,), (3,), (3,)]
    np.testing.assert_array_equal(b.initial_state(), [1, 2, 3, 4, 5, 6, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    pos, vel, ang, rates = b.output(HOVER)
    np.testing.assert_array_equal(pos, [1, 2, 3])
    np.testing.assert_array_equal(vel, [4, 5, 6])
    np.testing.assert_array_equal(ang, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(rates, [0.4, 0.5, 0.6])


def test_dynamics_at_rest_at_hover_has_zero_derivative():
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)])
    dx = b.derivative(HOVER, x=state())
    np.testing.assert_allclose(dx, np.zeros(12), atol=1e-14)


def test_dynamics_free_fall_without_thrust():
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)])
    dx = b.derivative([0, 0, 0, 0], x=state(pos=(1, 2, 3)))
    np.testing.assert_array_equal(dx, [0, 0, 0, 0, 0, -9.8, 0, 0, 0, 0, 0, 0])


def test_dynamics_tilted_at_hover_thrust():
    # T = m g, phi = 0.1, theta = 0, psi = 0.3 in eq. (7):
    # a_x = g (s_psi s_phi), a_y = g (-c_psi s_phi), a_z = -g + g c_phi
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)])
    dx = b.derivative(HOVER, x=state(ang=(0.1, 0.0, 0.3)))
    ax = 9.8 * 0.29552020666133955 * 0.09983341664682815   # 0.289135...
    ay = -9.8 * 0.955336489125606 * 0.09983341664682815    # -0.934669...
    az = -9.8 + 9.8 * 0.9950041652780258                   # -0.048959...
    np.testing.assert_allclose(dx[3:6], [ax, ay, az], rtol=1e-12)
    # thrust m g along the tilted body axis: a + g e_z is that axis times g, of length g
    assert math.isclose(np.linalg.norm(dx[3:6] + [0.0, 0.0, 9.8]), 9.8, rel_tol=1e-12)
    np.testing.assert_allclose(dx[[0, 1, 2, 6, 7, 8, 9, 10, 11]], 0.0, atol=1e-13)


def test_dynamics_tilted_with_all_three_angles():
    # phi = 0.1, theta = 0.2, psi = 0.3, T = m g:
    # a_x = g (s_psi s_phi + c_psi s_theta c_phi), a_y = g (-c_psi s_phi + s_psi s_theta c_phi),
    # a_z = g (c_theta c_phi - 1)
    sphi, cphi = 0.09983341664682815, 0.9950041652780258
    sth, cth = 0.19866933079506122, 0.9800665778412416
    spsi, cpsi = 0.29552020666133955, 0.955336489125606
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)])
    dx = b.derivative(HOVER, x=state(ang=(0.1, 0.2, 0.3)))
    expected = [9.8 * (spsi * sphi + cpsi * sth * cphi), 9.8 * (-cpsi * sphi + spsi * sth * cphi),
                9.8 * (cth * cphi - 1.0)]
    np.testing.assert_allclose(dx[3:6], expected, rtol=1e-12)
    assert math.isclose(np.linalg.norm(dx[3:6] + [0.0, 0.0, 9.8]), 9.8, rel_tol=1e-12)


def test_dynamics_drag():
    # v = (3, 4, 0), |v| = 5: f_d = -0.1536 * 5 * (3, 4, 0) = (-2.304, -3.072, 0) N; / 5 kg
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)])
    dx = b.derivative(HOVER, x=state(vel=(3.0, 4.0, 0.0)))
    np.testing.assert_allclose(dx[0:3], [3.0, 4.0, 0.0])  # r' = v
    np.testing.assert_allclose(dx[3:6], [-0.4608, -0.6144, 0.0], rtol=1e-12, atol=1e-14)
    # a vertical velocity: v = (0, 0, -2): f_d = -0.1536 * 2 * (-2) = +0.6144 N up; a_z = 0.12288
    dx = b.derivative(HOVER, x=state(vel=(0.0, 0.0, -2.0)))
    np.testing.assert_allclose(dx[3:6], [0.0, 0.0, 0.12288], rtol=1e-12, atol=1e-14)


def test_dynamics_rotational_coupling_terms():
    # Table 1 inertias, rates (1, 2, 3), no torques (hover):
    # phi'' = (0.078 - 0.1367) * 2 * 3 / 0.078 = -4.51538..., theta'' = 0.0587 * 1 * 3 / 0.078 = 2.25769...,
    # psi'' = (0.078 - 0.078) * 1 * 2 / 0.1367 = 0
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)])
    dx = b.derivative(HOVER, x=state(rates=(1.0, 2.0, 3.0)))
    np.testing.assert_allclose(dx[6:9], [1.0, 2.0, 3.0])  # eq. (2): eta' = omega_B
    np.testing.assert_allclose(dx[9:12], [-4.515384615384615, 2.2576923076923077, 0.0], rtol=1e-12, atol=1e-13)
    # distinct inertias 0.1, 0.2, 0.3: phi'' = -0.1 * 6 / 0.1 = -6, theta'' = 0.2 * 3 / 0.2 = 3,
    # psi'' = -0.1 * 2 / 0.3 = -2/3
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)], Ix=0.1, Iy=0.2, Iz=0.3)
    dx = b.derivative(HOVER, x=state(rates=(1.0, 2.0, 3.0)))
    np.testing.assert_allclose(dx[9:12], [-6.0, 3.0, -2.0 / 3.0], rtol=1e-12)


def test_dynamics_single_rotor_torques_give_angular_accelerations():
    # rotor 1 at 100 rad/s: T = 1.9851 N, tau = (0.496275, -0.39702, -0.07436) N m
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)])
    dx = b.derivative([100.0, 0, 0, 0], x=state())
    np.testing.assert_allclose(dx[9:12], [0.496275 / 0.078, -0.39702 / 0.078, -0.07436 / 0.1367], rtol=1e-12)
    assert math.isclose(dx[5], 1.9851 / 5.0 - 9.8, rel_tol=1e-12)


def test_dynamics_batch_invariant():
    x = [state((1, 2, 3), (0.5, -1.0, 2.0), (0.1, -0.2, 0.3), (0.4, 0.5, -0.6)),
         state(ang=(0.05, 0.05, 1.0), rates=(1, 2, 3)),
         state(vel=(3, 4, 0))]
    BlockUnderTest.batch_invariant(
        QuadcopterDynamics,
        [{}, {"m": 2.0, "Ix": 0.1, "Iy": 0.2, "Iz": 0.3, "kd": 0.0}, {"g": 9.81, "k": 3e-4, "b": 1e-5, "lx": 0.3}],
        inputs=[[HOVER], [[300.0, -250.0, 200.0, -260.0]], [[0.0, -10.0, 50.0, 0.0]]],
        in_shapes=[(4,)], x=x)


@pytest.mark.parametrize("shape", [(), (3,), (12,)])
def test_dynamics_needs_four_rotor_speeds(shape):
    with pytest.raises(ShapeError, match="vector of 4") as exc:
        BlockUnderTest(QuadcopterDynamics, in_shapes=[shape])
    assert exc.value.port == "omega"


@pytest.mark.parametrize("bad", [{"m": 0.0}, {"m": -5.0}, {"Ix": 0.0}, {"Iy": -0.078}, {"Iz": 0.0},
                                 {"k": 0.0}, {"b": -1e-6}, {"kd": -0.1}, {"g": -9.8},
                                 {"position0": [0.0, 0.0]}, {"velocity0": [0, 0, 0, 0]},
                                 {"angles0": [0.1]}, {"rates0": []}, {"m": float("inf")}])
def test_dynamics_param_validation(bad):
    with pytest.raises(ValidationError):
        QuadcopterDynamics.Params.model_validate(bad)


def test_dynamics_accepts_zero_drag_and_zero_gravity():
    b = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)], kd=0.0, g=0.0, b=0.0)
    dx = b.derivative([0, 0, 0, 0], x=state(vel=(3, 4, 0)))
    np.testing.assert_array_equal(dx, [3, 4, 0] + [0] * 9)


# -- ElectricMotor ---------------------------------------------------------------------------------


def test_motor_defaults_and_inertia():
    p = ElectricMotor.Params()
    assert math.isclose(p.Omega_idle, 3246 * 2 * math.pi / 60, rel_tol=1e-15)
    assert math.isclose(p.Omega_idle, 339.92, abs_tol=0.001)
    # I_m = 200 * 0.1 / 339.92 = 0.05884 kg m^2 (Table 1: 0.0588)
    i_m = motor_inertia(p.Ms, p.tc, p.Omega_idle)
    assert math.isclose(i_m, 0.0588, abs_tol=5e-5)
    assert math.isclose(i_m, 0.0588373, rel_tol=1e-6)
    assert p.u_max is None


def test_motor_derivative_at_a_state():
    # dOmega/dt = (Omega_idle U - Omega) / tc = (339.92032... * 0.5 - 100) / 0.1 = 699.60162...
    b = BlockUnderTest(ElectricMotor)
    assert b.block.input_ports()[0].feedthrough is False
    assert b.derivative(0.5, x=100.0) == pytest.approx(699.6016255920780, rel=1e-12)
    assert b.output(0.5, x=100.0) == 100.0
    # Omega_idle = 1000, tc = 0.05: (1000 * (-0.2) - 50) / 0.05 = -5000
    b = BlockUnderTest(ElectricMotor, Omega_idle=1000.0, tc=0.05)
    assert b.derivative(-0.2, x=50.0) == pytest.approx(-5000.0, rel=1e-12)


def test_motor_ms_cancels():
    a = BlockUnderTest(ElectricMotor, Ms=200.0, Omega_idle=1000.0, tc=0.05)
    b = BlockUnderTest(ElectricMotor, Ms=0.3, Omega_idle=1000.0, tc=0.05)
    assert a.derivative(0.7, x=120.0) == pytest.approx(b.derivative(0.7, x=120.0), rel=1e-12)
    assert a.derivative(0.7, x=120.0) == pytest.approx((700.0 - 120.0) / 0.05, rel=1e-12)


def test_motor_steady_state_is_idle_speed_times_voltage():
    b = BlockUnderTest(ElectricMotor)
    assert b.derivative(U_HOVER, x=OMEGA_HOVER) == pytest.approx(0.0, abs=1e-10)
    assert b.derivative(1.0, x=OMEGA_IDLE) == pytest.approx(0.0, abs=1e-10)
    assert b.derivative(-1.0, x=-OMEGA_IDLE) == pytest.approx(0.0, abs=1e-10)


def test_motor_voltage_limit_clips():
    b = BlockUnderTest(ElectricMotor, Omega_idle=1000.0, tc=0.1, u_max=1.0)
    assert b.derivative(1.5, x=200.0) == pytest.approx((1000.0 - 200.0) / 0.1)    # U clipped to 1
    assert b.derivative(-2.0, x=200.0) == pytest.approx((-1000.0 - 200.0) / 0.1)  # U clipped to -1
    assert b.derivative(0.5, x=200.0) == pytest.approx((500.0 - 200.0) / 0.1)     # inside: untouched
    free = BlockUnderTest(ElectricMotor, Omega_idle=1000.0, tc=0.1)
    assert free.derivative(1.5, x=200.0) == pytest.approx((1500.0 - 200.0) / 0.1)  # no limit by default


def test_motor_speed_limit_blocks_the_lag_only_at_the_limit():
    b = BlockUnderTest(ElectricMotor, Omega_idle=1000.0, tc=0.1, omega_max=500.0)
    assert b.derivative(1.5, x=500.0) == 0.0                                      # at the limit, pushing up
    assert b.derivative(0.2, x=500.0) == pytest.approx((200.0 - 500.0) / 0.1)     # at it, pulling back
    assert b.derivative(-1.5, x=-500.0) == 0.0
    assert b.derivative(1.5, x=499.0) == pytest.approx((1500.0 - 499.0) / 0.1)    # below: eq. (8)
    assert b.output(0.0, x=512.0) == 500.0 and b.output(0.0, x=-700.0) == -500.0
    assert ElectricMotor.Params().omega_max == pytest.approx(2 * 3246 * 2 * math.pi / 60, rel=1e-15)
    assert ElectricMotor.Params(omega_max=None).omega_max is None


def test_motor_speed_limit_holds_and_releases_without_windup():
    """U = +-3 drives toward +-3 Omega_idle = +-1019.8 rad/s: the speed follows
    3 Omega_idle (1 - exp(-t / tc)) until it reaches omega_max = 500 at
    t* = -tc ln(1 - 500 / 1019.76) = 0.0674 s, stays at 500 exactly, and from the drop to
    U = +-1 at t = 0.3 s decays at once as Omega_idle + (500 - Omega_idle) exp(-(t - 0.3) / tc)."""
    text = """
blockrun: 1
name: motor_limit
simulation: {t_end: 0.5, dt: 1.0e-3, solver: rk4}
blocks:
  u: {type: Step, time: 0.3, before: [3.0, -3.0], after: [1.0, -1.0]}
  motor: {type: ElectricMotor, omega_max: 500.0, initial: [0.0, 0.0], inputs: [u]}
record: {omega: motor}
"""
    res = Simulation(compile(load_text(text))).run()
    t, w = res.time, res["omega"]
    idle, tc = OMEGA_IDLE, 0.1
    t_star = -tc * math.log(1.0 - 500.0 / (3.0 * idle))
    assert t_star == pytest.approx(0.06740, abs=1e-5)
    free = t < t_star - 2e-3
    np.testing.assert_allclose(w[free, 0], 3.0 * idle * (1.0 - np.exp(-t[free] / tc)), rtol=1e-9, atol=1e-9)
    held = (t > t_star + 1e-3) & (t <= 0.3)
    assert held.sum() > 200
    assert np.all(w[held, 0] == 500.0) and np.all(w[held, 1] == -500.0)
    after = t > 0.3
    expected = idle + (500.0 - idle) * np.exp(-(t[after] - 0.3) / tc)
    np.testing.assert_allclose(w[after, 0], expected, rtol=1e-9)
    np.testing.assert_allclose(w[after, 1], -expected, rtol=1e-9)
    assert w[-1, 0] == pytest.approx(idle + 160.08 * math.exp(-2.0), abs=0.01)   # 361.58 rad/s
    assert np.max(np.abs(w)) == 500.0


def test_motor_speed_limit_rejects_an_initial_speed_beyond_it():
    with pytest.raises(ValidationError, match=r"initial .* must lie within \+-omega_max = \+-300 rad/s"):
        ElectricMotor.Params.model_validate({"omega_max": 300.0, "initial": [0.0, -350.0]})


def test_motor_vector_of_four():
    b = BlockUnderTest(ElectricMotor, in_shapes=[(4,)], Omega_idle=1000.0, tc=0.1, u_max=1.0,
                       initial=[1.0, -2.0, 3.0, -4.0])
    assert b.state_shape == (4,) and b.out_shapes == [(4,)]
    np.testing.assert_array_equal(b.initial_state(), [1.0, -2.0, 3.0, -4.0])
    dx = b.derivative([0.5, -0.5, 2.0, -2.0], x=[100.0, -100.0, 0.0, 0.0])
    np.testing.assert_allclose(dx, [4000.0, -4000.0, 10000.0, -10000.0], rtol=1e-12)
    np.testing.assert_array_equal(b.output([0, 0, 0, 0], x=[1, 2, 3, 4]), [1, 2, 3, 4])
    # a scalar initial spreads over four motors
    b = BlockUnderTest(ElectricMotor, in_shapes=[(4,)])
    assert b.state_shape == (4,)
    np.testing.assert_array_equal(b.initial_state(), [0.0, 0.0, 0.0, 0.0])


def test_motor_vector_shape_mismatch():
    with pytest.raises(ShapeError, match="initial") as exc:
        BlockUnderTest(ElectricMotor, in_shapes=[(4,)], initial=[0.0, 0.0, 0.0])
    assert exc.value.port == "voltage"


def test_motor_batch_invariant():
    BlockUnderTest.batch_invariant(
        ElectricMotor, [{"u_max": 1.0}, {"u_max": 0.5, "tc": 0.2}, {"u_max": 2.0, "Omega_idle": 500.0}],
        inputs=[[[0.7, -0.7, 0.7, -0.7]], [[1.0, -1.0, 0.2, 0.0]], [[3.0, -3.0, 1.5, -0.1]]],
        in_shapes=[(4,)], x=[[100.0, -100.0, 0.0, 5.0], [0.0, 0.0, 0.0, 0.0], [-300.0, 300.0, 10.0, 20.0]])
    BlockUnderTest.batch_invariant(ElectricMotor, [{}, {"tc": 0.05}, {"Ms": 10.0, "initial": 7.0}],
                                   inputs=[[0.1], [0.5], [-1.0]], x=[1.0, 2.0, 3.0])
    BlockUnderTest.batch_invariant(ElectricMotor, [{"omega_max": 2.0}, {"omega_max": 50.0}, {"omega_max": 2.5}],
                                   inputs=[[1.0], [0.5], [-1.0]], x=[2.0, 20.0, -2.5])


@pytest.mark.parametrize("bad", [{"Ms": 0.0}, {"Omega_idle": 0.0}, {"Omega_idle": -339.9}, {"tc": 0.0},
                                 {"tc": -0.1}, {"u_max": 0.0}, {"u_max": -1.0}, {"initial": [[1.0, 2.0]]},
                                 {"omega_max": 0.0}, {"omega_max": -5.0}])
def test_motor_param_validation(bad):
    with pytest.raises(ValidationError):
        ElectricMotor.Params.model_validate(bad)


# -- diagrams run by the engine -------------------------------------------------------------------

HOVER_DIAGRAM = """
blockrun: 1
name: hover
params:
  om_h: sqrt(5 * 9.8 / (4 * 1.9851e-4))
  u_h: om_h / rpm(3246)
simulation: {t_end: 2.0, dt: 1.0e-3, solver: rk4}
blocks:
  volts:  {type: Constant, value: [u_h, -u_h, u_h, -u_h]}
  motors: {type: ElectricMotor, initial: [om_h, -om_h, om_h, -om_h], inputs: [volts]}
  quad:   {type: QuadcopterDynamics, inputs: [motors]}
  forces: {type: RotorForces, inputs: [motors]}
"""


def test_hover_diagram_stays_at_the_origin():
    sim = Simulation(compile(load_text(HOVER_DIAGRAM, "<hover>")))
    sim.step(2000)
    assert math.isclose(sim.t, 2.0)
    for port in ("position", "velocity", "angles", "rates"):
        np.testing.assert_allclose(sim.signal(f"quad.{port}"), np.zeros(3), atol=1e-9, err_msg=port)
    np.testing.assert_allclose(sim.signal("motors"), HOVER, rtol=1e-12)
    assert math.isclose(float(sim.signal("forces.thrust")), 49.0, rel_tol=1e-12)
    np.testing.assert_allclose(sim.signal("forces.torques"), np.zeros(3), atol=1e-12)


MOTOR_STEP = """
blockrun: 1
name: motor_step
simulation: {t_end: 0.1, dt: 1.0e-3, solver: rk4}
blocks:
  volts: {type: Constant, value: 1.0}
  motor: {type: ElectricMotor, inputs: [volts]}
"""


def test_motor_step_response_is_first_order_with_time_constant_tc():
    # Omega(t) = Omega_idle (1 - exp(-t / tc)): 63.2 % of 339.92 rad/s (214.87) at t = tc = 0.1 s
    sim = Simulation(compile(load_text(MOTOR_STEP, "<motor>")))
    assert float(sim.signal("motor")) == 0.0
    for k in (50, 100, 300):                   # t = tc / 2, tc, 3 tc
        sim.step(k - sim.k)
        expected = OMEGA_IDLE * (1.0 - math.exp(-k * 1e-3 / 0.1))
        assert math.isclose(float(sim.signal("motor")), expected, rel_tol=1e-9), k


LOOP_DIAGRAM = """
blockrun: 1
name: vz_feedback
params:
  om_h: sqrt(5 * 9.8 / (4 * 1.9851e-4))
simulation: {t_end: 1.0, dt: 1.0e-3, solver: rk4}
blocks:
  vz:    {type: Selector, indices: 2, inputs: [quad.velocity]}
  fb:    {type: Gain, gain: [-10, 10, -10, 10], inputs: [vz]}
  speed: {type: Bias, bias: [om_h, -om_h, om_h, -om_h], inputs: [fb]}
  quad:  {type: QuadcopterDynamics, velocity0: [0, 0, 1], inputs: [speed]}
"""


def test_rotor_speeds_fed_back_from_the_state_form_no_algebraic_loop():
    # omega = hover -+ 10 vz: a direct loop through QuadcopterDynamics, legal since omega has no
    # feedthrough. Rising (vz > 0) lowers every |Omega_i|, so the climb rate decays, without
    # yawing (the four speeds keep equal magnitudes) or drifting sideways.
    sim = Simulation(compile(load_text(LOOP_DIAGRAM, "<loop>")))
    sim.step(1000)
    vel, pos = sim.signal("quad.velocity"), sim.signal("quad.position")
    assert 0.0 < vel[2] < 0.6
    np.testing.assert_array_equal(vel[:2], [0.0, 0.0])
    np.testing.assert_array_equal(pos[:2], [0.0, 0.0])
    np.testing.assert_allclose(sim.signal("quad.angles"), np.zeros(3), atol=1e-15)


# -- QuadcopterRigidBody against QuadcopterDynamics (its other tests: test_rigidbody.py) --------

@pytest.mark.parametrize("ang", [(0.2, -0.1, 0.5), (1.2, 0.9, -2.0)])
def test_rigid_body_and_small_angle_model_agree_on_translation_at_any_attitude(ang):
    """Both rotate the thrust with R = Rz(psi) Ry(theta) Rx(phi) and share eq. (5)'s drag: with the
    same attitude, velocity and rotor speeds their accelerations agree (only the kinematics differ)."""
    from blockrun.blocks.rigidbody import QuadcopterRigidBody
    omega, vel = [300.0, -250.0, 260.0, -280.0], [1.0, -2.0, 0.5]
    small = BlockUnderTest(QuadcopterDynamics, in_shapes=[(4,)], angles0=list(ang), velocity0=vel)
    rigid = BlockUnderTest(QuadcopterRigidBody, in_shapes=[(4,)], angles0=list(ang), velocity0=vel)
    np.testing.assert_allclose(rigid.derivative(omega)[3:6], small.derivative(omega)[3:6], rtol=1e-13)
    np.testing.assert_allclose(rigid.output(omega)[2], small.output(omega)[2], atol=1e-14)
