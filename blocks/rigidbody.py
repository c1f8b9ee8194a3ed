"""QuadcopterRigidBody: the full Newton-Euler quadcopter, any attitude (the paper's future work).

QuadcopterDynamics (eq. 7) uses the small-angle kinematics eta' = omega_B of eq. (2). This
block makes no small-angle assumption anywhere: the attitude is a unit quaternion, the body
rates follow Euler's equations for a rigid body, and the rotors, drag and frames are the
paper's (eqs. 3 and 5; rotor layout and spin directions as in `RotorForces`, ERRATA 4).
Frames: the world frame has Z up and gravity along -Z; the body frame is X_B, Y_B, Z_B with
the thrust along +Z_B. Angles are radians inside.
"""
from __future__ import annotations

import numpy as np
from pydantic import Field

from blockrun.engine import Block, Boolean, Port, register

from .quadcopter import (OMEGA_IDLE_DEFAULT, _DynamicsParams, _four_rotors, _non_negative, _vec3, motor_inertia,
                         rotor_forces)

#: eq. (8)'s rotor inertia with Table 1's motor values: 200 N m * 0.1 s / 3246 rpm [kg m^2]
IR_DEFAULT = motor_inertia(200.0, 0.1, OMEGA_IDLE_DEFAULT)


def quaternion_from_angles(phi, theta, psi):
    """The unit quaternion (w, x, y, z) of R = Rz(psi) Ry(theta) Rx(phi), arrays (N,) -> (N, 4)."""
    cr, sr = np.cos(0.5 * phi), np.sin(0.5 * phi)
    cp, sp = np.cos(0.5 * theta), np.sin(0.5 * theta)
    cy, sy = np.cos(0.5 * psi), np.sin(0.5 * psi)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=1)


def angles_from_quaternion(w, x, y, z):
    """(phi, theta, psi) of R = Rz(psi) Ry(theta) Rx(phi) from a unit quaternion, each (N,).

    theta is in [-pi/2, pi/2] (the argument of asin is clipped against rounding); phi and psi
    are in (-pi, pi]. At theta = +-pi/2 (gimbal lock) phi and psi are not separately defined."""
    phi = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def rotation_columns(w, x, y, z):
    """The rows of R (body -> world) of a unit quaternion: nine arrays (N,), row-major."""
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


class _RigidBodyParams(_DynamicsParams):
    angles0: _vec3("rad") = Field(
        [0.0, 0.0, 0.0], description="initial attitude (phi, theta, psi) of R = Rz(psi) Ry(theta) Rx(phi) [rad]")
    rates0: _vec3("rad/s") = Field(
        [0.0, 0.0, 0.0], description="initial body rates (p, q, r) about X_B, Y_B, Z_B [rad/s]")
    gyroscopic: Boolean = Field(False, description="add the rotors' gyroscopic torque -omega_B x (Ir sum Omega_i) Z_B [-]")
    Ir: _non_negative("kg m^2") = Field(IR_DEFAULT, description="inertia of one rotor about its axis, read with "
                                        "gyroscopic: 1; eq. (8)'s I_m = Ms tc / Omega_idle by default [kg m^2]")
    ground: Boolean = Field(False, description="a ground plane at z = 0 that the body rests on and lands on [-]")


@register
class QuadcopterRigidBody(Block):
    """Full Newton-Euler quadcopter: unit-quaternion attitude, Euler's equations, any angle.

    With q = (w, x, y, z) the attitude (body -> world, R(q)), omega_B = (p, q, r) the body
    rates, T and tau from the rotor speeds (eq. 3) and the drag f_d = -kd |v| v (eq. 5):
        r'  = v
        m v' = R(q) (0, 0, T) - (0, 0, m g) - kd |v| v
        q'  = q * (0, omega_B) / 2                       (quaternion product)
        I omega_B' = tau - omega_B x (I omega_B + h),    I = diag(Ix, Iy, Iz)
    with h = Ir (Omega_1 + Omega_2 + Omega_3 + Omega_4) Z_B the rotors' angular momentum when
    ``gyroscopic`` is set (signed speeds: Omega > 0 spins about +Z_B), else h = 0. The
    quaternion is renormalised after every step (a projection).

    With ``ground`` set, the plane z = 0 holds the body up: at z <= 0 moving down or at rest
    with the net vertical force pointing down, the body's acceleration and angular
    acceleration are zero, and after a step that ends below the plane the body is put on it
    (z = 0) with zero velocity and rates: a landing is inelastic and does not bounce; resting
    with idle rotors stays at z = 0; take-off starts when the thrust's vertical part exceeds
    the weight. The attitude is kept on the ground (the legs hold it).

    State (13 floats): [x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r].
    Ports: ``omega`` (float, vector of 4: signed rotor speeds [rad/s]) -> ``position``
    (vector of 3, world [m]), ``velocity`` (vector of 3, world [m/s]), ``angles`` (vector of
    3: phi about X, theta about Y, psi about Z of R = Rz(psi) Ry(theta) Rx(phi), the paper's
    names, [rad]), ``quaternion`` (vector of 4: w, x, y, z [1]), ``rates`` (vector of 3: body
    p, q, r [rad/s]), ``specific_force`` (vector of 3, body frame: what an accelerometer
    measures, (thrust + drag) / m, [m/s^2]). ``specific_force`` reads the rotor speeds now,
    so ``omega`` has direct feedthrough: rotor speeds come from motor states (ElectricMotor)
    in a closed loop; wired straight from a controller they form an algebraic loop.
    Params as QuadcopterDynamics (``angles0`` gives the initial attitude; ``rates0`` are body
    rates here), plus ``gyroscopic``, ``Ir`` and ``ground``.
    """

    family = "quadcopter"
    inputs = (Port("omega", shape=(4,), unit="rad/s", description="signed rotor speeds"),)
    outputs = (Port("position", shape=(3,), unit="m"), Port("velocity", shape=(3,), unit="m/s"),
               Port("angles", shape=(3,), unit="rad"), Port("quaternion", shape=(4,), unit="1"),
               Port("rates", shape=(3,), unit="rad/s"), Port("specific_force", shape=(3,), unit="m/s^2"))
    Params = _RigidBodyParams

    @property
    def has_project(self) -> bool:
        """Always: the quaternion is renormalised after every step."""
        return True

    def infer_shapes(self, in_shapes):
        _four_rotors(in_shapes)
        return [(3,), (3,), (3,), (4,), (3,), (3,)]

    def fallback_shapes(self):
        return [(3,), (3,), (3,), (4,), (3,), (3,)]

    def state_shape(self, p):
        return (13,)

    def initial_state(self, p):
        phi, theta, psi = p.angles0[:, 0], p.angles0[:, 1], p.angles0[:, 2]
        return np.concatenate([p.position0, p.velocity0, quaternion_from_angles(phi, theta, psi), p.rates0], axis=1)

    def _forces(self, u, x, p):
        """Thrust, body torques, the world force without gravity and R's rows, at state x."""
        thrust, tau = rotor_forces(u[0], p.k, p.b, p.lx, p.ly)  # eq. (3)
        rows = rotation_columns(x[:, 6], x[:, 7], x[:, 8], x[:, 9])
        vx, vy, vz = x[:, 3], x[:, 4], x[:, 5]
        kv = p.kd * np.sqrt(vx * vx + vy * vy + vz * vz)  # eq. (5): kd |v|
        force = (rows[2] * thrust - kv * vx, rows[5] * thrust - kv * vy, rows[8] * thrust - kv * vz)
        return thrust, tau, force, rows

    def output(self, t, u, x, xd, p):
        w, qx, qy, qz = x[:, 6], x[:, 7], x[:, 8], x[:, 9]
        phi, theta, psi = angles_from_quaternion(w, qx, qy, qz)
        _, _, force, r = self._forces(u, x, p)
        fx, fy, fz = (f / p.m for f in force)  # world frame; gravity is not felt by an accelerometer
        specific = np.stack([r[0] * fx + r[3] * fy + r[6] * fz, r[1] * fx + r[4] * fy + r[7] * fz,
                             r[2] * fx + r[5] * fy + r[8] * fz], axis=1)  # R^T f / m
        if self.params.ground:  # resting on the plane: it pushes up with the weight
            resting = self._on_ground(x, force[2], p)
            specific = np.where(resting[:, None], self._resting_specific_force(r, force, p), specific)
        return (x[:, 0:3].copy(), x[:, 3:6].copy(), np.stack([phi, theta, psi], axis=1),
                x[:, 6:10].copy(), x[:, 10:13].copy(), specific)

    @staticmethod
    def _resting_specific_force(r, force, p):
        """On the ground the acceleration is zero: the accelerometer reads -gravity, R^T (0, 0, g)."""
        g = p.g
        return np.stack([r[6] * g, r[7] * g, r[8] * g], axis=1)

    @staticmethod
    def _on_ground(x, fz, p):
        """(N,) True where the plane holds the body: at or below z = 0, not moving up, pushed down."""
        return (x[:, 2] <= 0.0) & (x[:, 5] <= 0.0) & (fz - p.m * p.g <= 0.0)

    def derivative(self, t, u, x, xd, p):
        _, tau, force, _ = self._forces(u, x, p)
        acc = np.stack([force[0] / p.m, force[1] / p.m, (force[2] - p.m * p.g) / p.m], axis=1)
        w, qx, qy, qz = x[:, 6], x[:, 7], x[:, 8], x[:, 9]
        wp, wq, wr = x[:, 10], x[:, 11], x[:, 12]
        dq = np.stack([-0.5 * (qx * wp + qy * wq + qz * wr), 0.5 * (w * wp + qy * wr - qz * wq),
                       0.5 * (w * wq + qz * wp - qx * wr), 0.5 * (w * wr + qx * wq - qy * wp)], axis=1)
        hx, hy, hz = p.Ix * wp, p.Iy * wq, p.Iz * wr  # I omega_B
        if self.params.gyroscopic:
            om = u[0]
            hz = hz + p.Ir * (om[:, 0] + om[:, 1] + om[:, 2] + om[:, 3])  # rotors' momentum along Z_B
        dw = np.stack([(tau[:, 0] - (wq * hz - wr * hy)) / p.Ix, (tau[:, 1] - (wr * hx - wp * hz)) / p.Iy,
                       (tau[:, 2] - (wp * hy - wq * hx)) / p.Iz], axis=1)  # Euler's equations
        dx = np.concatenate([x[:, 3:6], acc, dq, dw], axis=1)
        if self.params.ground:  # held by the plane: no motion at all (friction holds it sideways)
            dx = np.where(self._on_ground(x, force[2], p)[:, None], 0.0, dx)
        return dx

    def project(self, x, p):
        """Renormalise the quaternion; with ``ground``, put a body that ended below z = 0 on it at rest."""
        q = x[:, 6:10]
        norm = np.sqrt(q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2] + q[:, 3] * q[:, 3])
        out = np.concatenate([x[:, 0:6], q / norm[:, None], x[:, 10:13]], axis=1)
        if self.params.ground:
            below = out[:, 2] < 0.0
            landed = below[:, None]
            out = np.concatenate([out[:, 0:2], np.where(below, 0.0, out[:, 2])[:, None],
                                  np.where(landed, 0.0, out[:, 3:6]), out[:, 6:10],
                                  np.where(landed, 0.0, out[:, 10:13])], axis=1)
        return out
