"""Quadcopter blocks: RotorForces, QuadcopterDynamics, ElectricMotor.

The plant of the seed paper (section 2): rotor thrust and torques (eq. 3), the
Newton-Euler equations with quadratic air drag (eqs. 5 and 7) and the rotor motors
(eq. 8). Defaults are the paper's Table 1, in SI units (Omega_idle converted from rpm to
rad/s, ERRATA 3). Symbols follow the paper: phi is the angle about X_B and theta the angle
about Y_B (the paper calls theta "roll" and phi "pitch", the reverse of the usual names,
ERRATA 2); psi is the yaw about Z. Rotor speeds are signed: rotors 1 and 3 spin with
Omega > 0, rotors 2 and 4 with Omega < 0 (ERRATA 4); rotor i sits in the body frame at
1: (+lx, +ly), 2: (-lx, +ly), 3: (-lx, -ly), 4: (+lx, -ly).
"""
from __future__ import annotations

import math
from typing import Annotated, Any, Optional

import numpy as np
from pydantic import Field, model_validator

from blockrun.engine import Block, Bounds, Length, ParamsModel, Port, Scalar, ScalarOrVector, ShapeError, Vector, ops, register
from blockrun.engine.model.block import broadcast, shape_text
from blockrun.engine.model.params import field_error

#: Table 1's idle speed, 3246 rpm, in rad/s (ERRATA 3).
OMEGA_IDLE_DEFAULT = 3246.0 * 2.0 * math.pi / 60.0
#: ElectricMotor's default rotor speed limit: the paper gives none; twice the idle speed
#: (6492 rpm) lies above every shipped flight (the flip of quad_track peaks at 430 rad/s).
OMEGA_MAX_DEFAULT = 2.0 * OMEGA_IDLE_DEFAULT


def rotor_forces(omega: np.ndarray, k: np.ndarray, b: np.ndarray, lx: np.ndarray,
                 ly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total thrust and body torques of the four rotors, eq. (3).

    `omega` is ``(N, 4)`` signed rotor speeds [rad/s]; `k`, `b`, `lx`, `ly` are ``(N,)``.
    Returns ``T`` ``(N,)`` [N] and ``(tau_phi, tau_theta, tau_psi)`` ``(N, 3)`` [N m].
    """
    sq = omega * omega
    s1, s2, s3, s4 = sq[:, 0], sq[:, 1], sq[:, 2], sq[:, 3]
    thrust = k * (s1 + s2 + s3 + s4)  # eq. (3)
    tau_phi = k * ly * (s1 + s2 - s3 - s4)  # eq. (3)
    tau_theta = k * lx * (-s1 + s2 + s3 - s4)  # eq. (3)
    # eq. (3) written as the paper's sum of -sgn(Omega_i) b Omega_i^2 (section 2): it equals
    # b(-O1^2 + O2^2 - O3^2 + O4^2) for the spin directions O1, O3 > 0, O2, O4 < 0 (ERRATA 4)
    # and stays right if a rotor is driven the other way.
    tau_psi = -b * np.sum(omega * np.abs(omega), axis=1)
    return thrust, np.stack([tau_phi, tau_theta, tau_psi], axis=1)


def motor_inertia(Ms: Any, tc: Any, Omega_idle: Any) -> Any:
    """Rotor inertia ``I_m = Ms tc / Omega_idle`` [kg m^2] (text after eq. 8)."""
    return Ms * tc / Omega_idle


def _positive(unit: str) -> Any:
    """A Scalar param that must be finite and > 0 (`unit` for the message)."""
    return Annotated[Scalar, Bounds(gt=0, unit=unit)]


def _non_negative(unit: str) -> Any:
    """A Scalar param that must be finite and >= 0."""
    return Annotated[Scalar, Bounds(ge=0, unit=unit)]


def _vec3(unit: str) -> Any:
    """A Vector param of exactly 3 finite values."""
    return Annotated[Vector, Length(3), Bounds(unit=unit)]


def _four_rotors(in_shapes) -> None:
    shape = in_shapes[0]
    if shape is not None and tuple(shape) != (4,):
        raise ShapeError(f"omega is a {shape_text(tuple(shape))}; expected a vector of 4 rotor speeds",
                         "omega", "use a Mux of the four rotor speeds [Omega_1, Omega_2, Omega_3, Omega_4]")


# ----------------------------------------------------------------------------------------------


class _RotorParams(ParamsModel):
    k: _positive("kg m") = Field(1.9851e-4, description="lift constant, thrust of a rotor T_i = k Omega_i^2, > 0 [kg m]")
    b: _non_negative("kg m^2") = Field(7.436e-6, description="rotor drag constant, reaction torque b Omega_i^2, >= 0 [kg m^2]")
    lx: _positive("m") = Field(0.2, description="rotor position along X_B (rotors at +-lx), > 0 [m]")
    ly: _positive("m") = Field(0.25, description="rotor position along Y_B (rotors at +-ly), > 0 [m]")


@register
class RotorForces(Block):
    """Thrust and body torques of the four rotors from their signed speeds, eq. (3).

    ``T = k sum_i Omega_i^2``,
    ``tau_phi = k ly (O1^2 + O2^2 - O3^2 - O4^2)``,
    ``tau_theta = k lx (-O1^2 + O2^2 + O3^2 - O4^2)``,
    ``tau_psi = -b sum_i Omega_i |Omega_i|`` (= ``b (-O1^2 + O2^2 - O3^2 + O4^2)`` when
    O1, O3 > 0 and O2, O4 < 0, the paper's spin directions; ERRATA 4).
    Rotor positions in the body frame: 1 (+lx, +ly), 2 (-lx, +ly), 3 (-lx, -ly), 4 (+lx, -ly).
    tau_phi acts about X_B, tau_theta about Y_B, tau_psi about Z_B.

    Ports: ``omega`` (float, vector of 4: signed rotor speeds [rad/s]) -> ``thrust`` (float,
    scalar [N]), ``torques`` (float, vector of 3: tau_phi, tau_theta, tau_psi [N m]).
    Wire it to the same rotor speeds as a `QuadcopterDynamics` to record T and tau.
    """

    family = "quadcopter"
    inputs = (Port("omega", shape=(4,), unit="rad/s", description="signed rotor speeds"),)
    outputs = (Port("thrust", shape=(), unit="N"), Port("torques", shape=(3,), unit="N*m"))
    Params = _RotorParams

    def infer_shapes(self, in_shapes):
        _four_rotors(in_shapes)
        return [(), (3,)]

    def output(self, t, u, x, xd, p):
        return rotor_forces(u[0], p.k, p.b, p.lx, p.ly)


# ----------------------------------------------------------------------------------------------


class _DynamicsParams(_RotorParams):
    m: _positive("kg") = Field(5.0, description="mass, > 0 [kg]")
    g: _non_negative("m/s^2") = Field(9.8, description="gravity acceleration, acting along -Z, >= 0 [m/s^2]")
    Ix: _positive("kg m^2") = Field(0.078, description="moment of inertia about X_B, > 0 [kg m^2]")
    Iy: _positive("kg m^2") = Field(0.078, description="moment of inertia about Y_B, > 0 [kg m^2]")
    Iz: _positive("kg m^2") = Field(0.1367, description="moment of inertia about Z_B, > 0 [kg m^2]")
    kd: _non_negative("kg/m") = Field(0.1536, description="air drag coefficient, f_d = -kd |v| v, >= 0 [kg/m]")
    position0: _vec3("m") = Field([0.0, 0.0, 0.0], description="initial position (x, y, z) [m]")
    velocity0: _vec3("m/s") = Field([0.0, 0.0, 0.0], description="initial velocity (vx, vy, vz) [m/s]")
    angles0: _vec3("rad") = Field([0.0, 0.0, 0.0], description="initial angles (phi, theta, psi) [rad]")
    rates0: _vec3("rad/s") = Field([0.0, 0.0, 0.0],
                           description="initial angle rates (phi_dot, theta_dot, psi_dot) [rad/s]")


@register
class QuadcopterDynamics(Block):
    """Rigid-body quadcopter driven by its four rotor speeds: eq. (7) with T, tau from eq. (3).

    With R = Rz(psi) Ry(theta) Rx(phi) (the standard ZYX matrix; eq. (1) has typos, ERRATA 1),
    the thrust R (0, 0, T) and the drag f_d = -kd |v| v (eq. 5):
        m x'' = (s_psi s_phi + c_psi s_theta c_phi) T - kd |v| vx
        m y'' = (-c_psi s_phi + s_psi s_theta c_phi) T - kd |v| vy
        m z'' = -m g + c_theta c_phi T - kd |v| vz
        Ix phi''   = (Iy - Iz) theta' psi' + tau_phi
        Iy theta'' = (Iz - Ix) phi' psi' + tau_theta
        Iz psi''   = (Ix - Iy) phi' theta' + tau_psi
    and the small-angle kinematics of eq. (2): r' = v, eta' = omega_B, so the angle rates
    (phi', theta', psi') are the state variables.

    State (12 floats): [x, y, z, vx, vy, vz, phi, theta, psi, phi', theta', psi'].
    Ports: ``omega`` (float, vector of 4: signed rotor speeds [rad/s]; no feedthrough) ->
    ``position`` (float, vector of 3: x, y, z [m]), ``velocity`` (float, vector of 3 [m/s]),
    ``angles`` (float, vector of 3: phi, theta, psi [rad]), ``rates`` (float, vector of 3:
    phi', theta', psi' [rad/s]). Inertial frame: Z up, gravity along -Z.
    The outputs read the state only (feedthrough False), so a controller that feeds rotor
    speeds straight back (ideal motors) forms no algebraic loop; the thrust and torques
    themselves are not outputs: wire a `RotorForces` block to the same rotor speeds to
    record them.

    Assumptions of the model (section 2): a rigid body with its centre of mass at O_B and a
    diagonal inertia matrix; small-angle kinematics eta' = omega_B (eq. 2), used even though
    tilts reach 30 degrees in the paper's manoeuvres; no ground contact (z may go negative);
    no rotor reaction or gyroscopic torques (left out of eq. 7); angles: phi about X_B
    (the paper's "pitch"), theta about Y_B (the paper's "roll"), psi about Z (ERRATA 2),
    in radians. Rotor layout and spin directions as in `RotorForces` (ERRATA 4).
    """

    family = "quadcopter"
    inputs = (Port("omega", shape=(4,), feedthrough=False, unit="rad/s",
                    description="signed rotor speeds"),)
    outputs = (Port("position", shape=(3,), unit="m"), Port("velocity", shape=(3,), unit="m/s"),
               Port("angles", shape=(3,), unit="rad"), Port("rates", shape=(3,), unit="rad/s"))
    Params = _DynamicsParams

    def infer_shapes(self, in_shapes):
        _four_rotors(in_shapes)
        return [(3,), (3,), (3,), (3,)]

    def fallback_shapes(self):
        return [(3,), (3,), (3,), (3,)]

    def state_shape(self, p):
        return (12,)

    def initial_state(self, p):
        return np.concatenate([p.position0, p.velocity0, p.angles0, p.rates0], axis=1)

    def output(self, t, u, x, xd, p):
        return x[:, 0:3].copy(), x[:, 3:6].copy(), x[:, 6:9].copy(), x[:, 9:12].copy()

    def derivative(self, t, u, x, xd, p):
        vel = x[:, 3:6]
        phi, theta, psi = x[:, 6], x[:, 7], x[:, 8]
        dphi, dtheta, dpsi = x[:, 9], x[:, 10], x[:, 11]
        thrust, tau = rotor_forces(u[0], p.k, p.b, p.lx, p.ly)  # eq. (3)
        sphi, cphi = np.sin(phi), np.cos(phi)
        sth, cth = np.sin(theta), np.cos(theta)
        spsi, cpsi = np.sin(psi), np.cos(psi)
        # third column of R = Rz(psi) Ry(theta) Rx(phi): the direction of the thrust, eq. (4)
        axis = np.stack([spsi * sphi + cpsi * sth * cphi, -cpsi * sphi + spsi * sth * cphi, cth * cphi], axis=1)
        drag = (p.kd * np.sqrt(ops.total(vel * vel)))[:, None] * vel  # eq. (5), with the sign below
        gravity = np.stack([np.zeros_like(p.g), np.zeros_like(p.g), p.m * p.g], axis=1)
        acc = (axis * thrust[:, None] - gravity - drag) / p.m[:, None]  # eq. (7), translation
        ddphi = ((p.Iy - p.Iz) * dtheta * dpsi + tau[:, 0]) / p.Ix  # eq. (7)
        ddtheta = ((p.Iz - p.Ix) * dphi * dpsi + tau[:, 1]) / p.Iy  # eq. (7)
        ddpsi = ((p.Ix - p.Iy) * dphi * dtheta + tau[:, 2]) / p.Iz  # eq. (7)
        # eq. (2): r' = v and eta' = omega_B (small angles)
        return np.concatenate([vel, acc, x[:, 9:12], np.stack([ddphi, ddtheta, ddpsi], axis=1)], axis=1)


# ----------------------------------------------------------------------------------------------


class _MotorParams(ParamsModel):
    Ms: _positive("N m") = Field(200.0, description="motor starting torque, > 0 (cancels out of the dynamics) [N m]")
    Omega_idle: _positive("rad/s") = Field(OMEGA_IDLE_DEFAULT,
                               description="idle speed at U = 1, > 0; Table 1's 3246 rpm, type rpm(3246) [rad/s]")
    tc: _positive("s") = Field(0.1, description="motor time constant, > 0 [s]")
    u_max: Optional[_positive("normalized volts")] = Field(None, description="voltage limit, U clipped to [-u_max, u_max] before "
                                                      "eq. (8), > 0; no limit if omitted (as in the paper) [-]")
    omega_max: Optional[_positive("rad/s")] = Field(
        OMEGA_MAX_DEFAULT, description="rotor speed limit: |Omega| <= omega_max, > 0; the default, twice "
        "Table 1's idle speed (680 rad/s), is above every shipped flight; null for none [rad/s]")
    initial: ScalarOrVector = Field(0.0, description="initial rotor speed Omega(0) (scalar, or a vector) [rad/s]")

    @model_validator(mode="after")
    def _initial_within_limit(self):
        if self.omega_max is not None and np.any(np.abs(np.asarray(self.initial, dtype=float)) > self.omega_max):
            raise field_error(self, "initial", f"initial ({self.initial}) must lie within +-omega_max = "
                                               f"+-{self.omega_max:g} rad/s")
        return self


@register
class ElectricMotor(Block):
    """DC motor driving a rotor, eq. (8): ``I_m dOmega/dt = Ms (U - Omega / Omega_idle)``.

    With ``I_m = Ms tc / Omega_idle`` this is ``dOmega/dt = (Omega_idle U - Omega) / tc``: a
    first-order lag with time constant tc whose steady state is ``Omega = Omega_idle U``.
    Only Omega_idle and tc enter the dynamics; Ms cancels (ERRATA "motor values"). With
    Table 1's values I_m = 200 * 0.1 / 339.92 = 0.0588 kg m^2, as the table says
    (`motor_inertia`). The voltage U is normalized (U = 1 gives the idle speed) and signed:
    rotors 2 and 4 run on negative voltage. If ``u_max`` is set, U is first clipped to
    ``[-u_max, u_max]``; by default there is no voltage limit, as in the paper.

    Rotor speed limit ``omega_max`` (a motor's top speed; default 2 Omega_idle = 680 rad/s,
    above every shipped flight, so it changes nothing unless reached; null for none): the
    speed stays in ``[-omega_max, omega_max]`` as in a saturating integrator,
    ``dOmega/dt = 0`` where ``Omega >= omega_max`` and the lag pushes up (or ``<= -omega_max``
    and it pushes down), the state is clipped after each step and ``omega = clip(Omega)``,
    so the speed leaves the limit as soon as the voltage asks for less (no wind-up).

    Ports: ``voltage`` (float, scalar or vector; a vector of 4 drives four motors in one
    block; no feedthrough) -> ``omega`` (float, the broadcast of ``voltage`` and ``initial``:
    the rotor speed, the state [rad/s]). Units: Ms in N m, Omega_idle in rad/s (write
    ``rpm(3246)`` in a diagram), tc in s, U in normalized volts [-].
    Inside a feedback loop give ``initial`` the loop's shape (e.g. four speeds) so the
    output shape is known.
    """

    family = "quadcopter"
    inputs = (Port("voltage", feedthrough=False, unit="-", description="normalized motor voltage"),)
    outputs = (Port("omega", unit="rad/s"),)
    Params = _MotorParams
    broadcast_params = ("Ms", "Omega_idle", "tc", "initial")
    runtime_params = ("Ms", "Omega_idle", "tc", "initial")  # bind reshapes u_max and omega_max only

    def runtime_bounds(self, name):
        limit = self.params.omega_max
        return [Bounds(ge=-limit, le=limit, unit="rad/s")] if name == "initial" and limit is not None else []

    def infer_shapes(self, in_shapes):
        v = in_shapes[0]
        if v is None:
            return [None]
        init = self.param_shape("initial")
        try:
            return [broadcast(tuple(v), init)]
        except ValueError:
            raise ShapeError(f"voltage is a {shape_text(tuple(v))} but initial is a {shape_text(init)}",
                             "voltage", "give initial the voltage's length, or a scalar") from None

    def fallback_shapes(self):
        return [self.param_shape("initial")]

    def state_shape(self, p):
        return p.out_shapes[0]

    def initial_state(self, p):
        return p.initial

    @property
    def has_project(self) -> bool:
        """Only a speed-limited motor clips its state after a step."""
        return self.params.omega_max is not None

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        rank = len(shapes.outputs[0]) if shapes.outputs else 0
        for name in ("u_max", "omega_max"):
            limit = getattr(p, name)
            if limit is not None:
                setattr(p, name, limit.reshape(limit.shape + (1,) * rank))
        return p

    def output(self, t, u, x, xd, p):
        return self.project(x, p)

    def derivative(self, t, u, x, xd, p):
        volts = np.broadcast_to(u[0].reshape(u[0].shape + (1,) * (x.ndim - u[0].ndim)), x.shape)
        if p.u_max is not None:
            volts = np.clip(volts, -p.u_max, p.u_max)
        i_m = motor_inertia(p.Ms, p.tc, p.Omega_idle)
        rate = p.Ms * (volts - x / p.Omega_idle) / i_m  # eq. (8)
        if p.omega_max is None:
            return rate
        return np.where(((x >= p.omega_max) & (rate > 0)) | ((x <= -p.omega_max) & (rate < 0)), 0.0, rate)

    def project(self, x, p):
        return x if p.omega_max is None else np.clip(x, -p.omega_max, p.omega_max)
