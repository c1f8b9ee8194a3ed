"""Hand-written baselines of diagrams/quad_fl.yaml: the same closed loop, written directly.

The plant is eq. (7) with the rotor forces of eq. (3) and the drag of eq. (5); four motors
follow eq. (8); the controller is eqs. (9)-(18) with the diagram's stick mapping, its
position hold (x_d, y_d latch where the right stick is released) and its joystick script.
Parameters are Table 1 and Table 2 of the paper, as in the diagram. RK4 at dt = 1e-3.

Three versions of one model:

- `run_python`: plain Python floats and the `math` module, as a careful engineer would write
  it by hand (the baseline the fused backend is measured against);
- `run_numba`: the same `derivatives` function compiled with numba's @njit, with an @njit
  RK4 loop (import numba only when used);
- `run_numpy`: a batch of N instances vectorized with numpy, state (18, N) (optionally keeping
  the state of every step).

Timing follows the diagram's semantics: the sticks are read once per step at t_k (with the
`Step` rounding tolerance 1e-9) and held over the RK4 stages; the hold set points are
updated once per step at t_k, while the stick is deflected.

State (18 floats): x, y, z, vx, vy, vz, phi, theta, psi, phi', theta', psi' (eq. 7), the
four signed rotor speeds Omega_1..4 (eq. 8), and the integrated set points psi_d, z_d.
"""
from __future__ import annotations

import math

import numpy as np

# Table 1 (SI units)
M = 5.0                     # mass [kg]
G = 9.8                     # gravity [m/s^2]
IX, IY, IZ = 0.078, 0.078, 0.1367   # inertia [kg m^2]
K = 1.9851e-4               # lift constant [kg m]
B = 7.436e-6                # rotor drag constant [kg m^2]
LX, LY = 0.2, 0.25          # rotor offsets [m]
KD = 0.1536                 # air drag [kg/m]
OMEGA_IDLE = 3246.0 * 2.0 * math.pi / 60.0   # [rad/s]
TC = 0.1                    # motor time constant [s]
# Table 2
K1_X, K2_X, K1_Y, K2_Y, K1_Z, K2_Z = 0.05, 0.75, 0.05, 0.75, 2.0, 10.0
K1_PHI, K2_PHI, K1_THETA, K2_THETA, K1_PSI, K2_PSI = 12.0, 4.0, 12.0, 4.0, 1.0, 5.0
K_M = 200.0
# stick mapping
CLIMB_RATE_MAX = 1.0                   # [m/s]
YAW_RATE_MAX = math.radians(45.0)      # [rad/s]
TILT_MAX = math.radians(30.0)          # [rad]

DT = 1e-3
N_STATE = 18
#: [t, left_x, left_y, right_x, right_y], each row held until the next (the diagram's script)
SCRIPT = (
    (0.0, 0.0, 0.0, 0.0, 0.0),
    (1.0, 0.0, 0.5, 0.0, 0.0),
    (3.0, 0.0, 0.0, 0.0, 0.0),
    (6.0, -1.0, 0.0, 0.0, 0.0),
    (9.0, 0.0, 0.0, 0.0, 0.0),
    (12.0, 0.0, 0.0, 0.0, 1.0),
    (15.0, 0.0, 0.0, 0.0, 0.0),
)
JUMP_TOL = 1e-9

OMEGA_HOVER = math.sqrt(M * G / (4.0 * K))
# eq. (9) coefficients, rotors 1..4 at (+lx,+ly), (-lx,+ly), (-lx,-ly), (+lx,-ly)
C_T = 1.0 / (4.0 * K)
C_PHI = 1.0 / (4.0 * K * LY)
C_THETA = 1.0 / (4.0 * K * LX)
C_PSI = 1.0 / (4.0 * B)
# eq. (18)
U_FB = (1.0 - TC * K_M) / OMEGA_IDLE
U_FF = TC * K_M / OMEGA_IDLE


def initial_state() -> list:
    """At rest at the origin, rotors at hover speed (1 and 3 positive, 2 and 4 negative)."""
    s = [0.0] * N_STATE
    s[12:16] = [OMEGA_HOVER, -OMEGA_HOVER, OMEGA_HOVER, -OMEGA_HOVER]
    return s


def derivatives(s, left_x, left_y, right_x, right_y, x_d, y_d):
    """The closed loop's state derivative: controller (9)-(18), motors (8), plant (7); then,
    after the 18 derivatives, what the diagram records that is not a state: the motor
    voltages u1..u4 of eq. (18) and the desired angles phi_d, theta_d (the RK4 loops read
    only the first 18 values)."""
    (x, y, z, vx, vy, vz, phi, theta, psi, p, q, r,
     w1, w2, w3, w4, psi_d, z_d) = s
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    # stick mapping: rates from the left stick, angles from the right stick
    psi_dot_d = YAW_RATE_MAX * left_x
    z_dot_d = CLIMB_RATE_MAX * left_y
    # vertical motion, eqs. (16) and (10)
    a3 = K1_Z * (z_d - z) + K2_Z * (z_dot_d - vz)
    thrust_d = (M * (G + a3) + KD * speed * vz) / (cth * cphi)
    # horizontal motion: stick angles, or position hold by eqs. (16), (13), (15)
    if right_x != 0.0 or right_y != 0.0:
        theta_d = TILT_MAX * right_x
        phi_d = TILT_MAX * right_y
    else:
        at_x = K1_X * (x_d - x) - K2_X * vx + KD / M * speed * vx
        at_y = K1_Y * (y_d - y) - K2_Y * vy + KD / M * speed * vy
        at_z = a3 + G + KD / M * speed * vz
        theta_d = math.atan((at_x * cpsi + at_y * spsi) / at_z)
        phi_d = math.asin((at_x * spsi - at_y * cpsi) / math.sqrt(at_x * at_x + at_y * at_y + at_z * at_z))
    theta_d = min(max(theta_d, -TILT_MAX), TILT_MAX)
    phi_d = min(max(phi_d, -TILT_MAX), TILT_MAX)
    # attitude, eq. (11) (desired angle rates zero except psi'_d)
    tau_phi = (IZ - IY) * q * r + IX * (K1_PHI * (phi_d - phi) - K2_PHI * p)
    tau_theta = (IX - IZ) * p * r + IY * (K1_THETA * (theta_d - theta) - K2_THETA * q)
    tau_psi = (IY - IX) * p * q + IZ * (K1_PSI * (psi_d - psi) + K2_PSI * (psi_dot_d - r))
    # rotor speeds, eq. (9), negative radicands clipped to zero
    t_ = C_T * thrust_d
    ph = C_PHI * tau_phi
    th = C_THETA * tau_theta
    ps = C_PSI * tau_psi
    o1 = math.sqrt(max(t_ + ph - th - ps, 0.0))
    o2 = -math.sqrt(max(t_ + ph + th + ps, 0.0))
    o3 = math.sqrt(max(t_ - ph + th - ps, 0.0))
    o4 = -math.sqrt(max(t_ - ph - th + ps, 0.0))
    # motor voltages, eq. (18), and motors, eq. (8): Omega' = (Omega_idle U - Omega) / tc
    u1, u2, u3, u4 = U_FB * w1 + U_FF * o1, U_FB * w2 + U_FF * o2, U_FB * w3 + U_FF * o3, U_FB * w4 + U_FF * o4
    dw1 = (OMEGA_IDLE * u1 - w1) / TC
    dw2 = (OMEGA_IDLE * u2 - w2) / TC
    dw3 = (OMEGA_IDLE * u3 - w3) / TC
    dw4 = (OMEGA_IDLE * u4 - w4) / TC
    # rotor thrust and torques, eq. (3)
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    thrust = K * (s1 + s2 + s3 + s4)
    t_phi = K * LY * (s1 + s2 - s3 - s4)
    t_theta = K * LX * (-s1 + s2 + s3 - s4)
    t_psi = -B * (w1 * abs(w1) + w2 * abs(w2) + w3 * abs(w3) + w4 * abs(w4))
    # plant, eq. (7) with the drag of eq. (5)
    drag = KD * speed
    ax = ((spsi * sphi + cpsi * sth * cphi) * thrust - drag * vx) / M
    ay = ((-cpsi * sphi + spsi * sth * cphi) * thrust - drag * vy) / M
    az = (cth * cphi * thrust - M * G - drag * vz) / M
    dp = ((IY - IZ) * q * r + t_phi) / IX
    dq = ((IZ - IX) * p * r + t_theta) / IY
    dr = ((IX - IY) * p * q + t_psi) / IZ
    return (vx, vy, vz, ax, ay, az, p, q, r, dp, dq, dr,
            dw1, dw2, dw3, dw4, psi_dot_d, z_dot_d, u1, u2, u3, u4, phi_d, theta_d)


def run_python(n_steps: int, dt: float = DT, record: bool = False):
    """`n_steps` RK4 steps from t = 0. Returns the final state, and with `record` the lists
    of t, z and psi at every t_k and at the end."""
    s = initial_state()
    h2, h6 = 0.5 * dt, dt / 6.0
    row, last = 0, len(SCRIPT) - 1
    x_d = y_d = 0.0
    ts, zs, psis = [], [], []
    for k in range(n_steps):
        t = k * dt
        while row < last and t >= SCRIPT[row + 1][0] - JUMP_TOL * max(1.0, SCRIPT[row + 1][0]):
            row += 1
        _, lx, ly, rx, ry = SCRIPT[row]
        if rx != 0.0 or ry != 0.0:  # stick deflected: the hold set points track the position
            x_d, y_d = s[0], s[1]
        if record:
            ts.append(t)
            zs.append(s[2])
            psis.append(s[8])
        k1 = derivatives(s, lx, ly, rx, ry, x_d, y_d)
        k2 = derivatives([a + h2 * b for a, b in zip(s, k1)], lx, ly, rx, ry, x_d, y_d)
        k3 = derivatives([a + h2 * b for a, b in zip(s, k2)], lx, ly, rx, ry, x_d, y_d)
        k4 = derivatives([a + dt * b for a, b in zip(s, k3)], lx, ly, rx, ry, x_d, y_d)
        s = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
    if record:
        ts.append(n_steps * dt)
        zs.append(s[2])
        psis.append(s[8])
        return s, (ts, zs, psis)
    return s


#: the columns of quad_fl.yaml's signals.csv, in its order
CSV_HEADER = ("time,x,y,z,phi,theta,psi,vx,vy,vz,omega1,omega2,omega3,omega4,u1,u2,u3,u4,"
              "z_d,psi_d,phi_d,theta_d")


def run_python_csv(n_steps: int, path, dt: float = DT) -> list:
    """`run_python` writing what ``blockrun diagrams/quad_fl.yaml`` writes: signals.csv with
    the time and 21 columns at every t_k and at the end, each float as its repr (the shortest
    text that reads back exactly), a line at a time, as an engineer would write it by hand.
    Returns the final state."""
    s = initial_state()
    h2, h6 = 0.5 * dt, dt / 6.0
    row, last = 0, len(SCRIPT) - 1
    x_d = y_d = 0.0
    with open(path, "w") as f:
        f.write(CSV_HEADER + "\n")
        for k in range(n_steps + 1):
            t = k * dt
            while row < last and t >= SCRIPT[row + 1][0] - JUMP_TOL * max(1.0, SCRIPT[row + 1][0]):
                row += 1
            _, lx, ly, rx, ry = SCRIPT[row]
            if rx != 0.0 or ry != 0.0:
                x_d, y_d = s[0], s[1]
            k1 = derivatives(s, lx, ly, rx, ry, x_d, y_d)
            f.write(",".join(map(repr, (t, s[0], s[1], s[2], s[6], s[7], s[8], s[3], s[4], s[5], s[12], s[13],
                                        s[14], s[15], *k1[18:22], s[17], s[16], k1[22], k1[23]))) + "\n")
            if k == n_steps:
                break
            k2 = derivatives([a + h2 * b for a, b in zip(s, k1)], lx, ly, rx, ry, x_d, y_d)
            k3 = derivatives([a + h2 * b for a, b in zip(s, k2)], lx, ly, rx, ry, x_d, y_d)
            k4 = derivatives([a + dt * b for a, b in zip(s, k3)], lx, ly, rx, ry, x_d, y_d)
            s = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
    return s


# -- numba: the same `derivatives`, compiled -------------------------------------------------------

_NUMBA: dict = {}


def numba_runner():
    """An @njit ``run(n_steps, dt, script, s0, rec)`` on the same `derivatives` (compiled on
    first use; call it once before timing). `rec` is an (n_steps + 1, 2) array for z, psi
    at every t_k (or a (0, 2) array for none). Returns the final state."""
    if "run" in _NUMBA:
        return _NUMBA["run"]
    import numba

    deriv = numba.njit(cache=False)(derivatives)

    @numba.njit(cache=False)
    def run(n_steps, dt, script, s0, rec):
        s = s0.copy()
        tmp = np.empty(N_STATE)
        h2, h6 = 0.5 * dt, dt / 6.0
        row, last = 0, script.shape[0] - 1
        x_d = 0.0
        y_d = 0.0
        keep = rec.shape[0] > 0
        for k in range(n_steps):
            t = k * dt
            while row < last and t >= script[row + 1, 0] - JUMP_TOL * max(1.0, script[row + 1, 0]):
                row += 1
            lx, ly, rx, ry = script[row, 1], script[row, 2], script[row, 3], script[row, 4]
            if rx != 0.0 or ry != 0.0:
                x_d = s[0]
                y_d = s[1]
            if keep:
                rec[k, 0] = s[2]
                rec[k, 1] = s[8]
            k1 = deriv(s, lx, ly, rx, ry, x_d, y_d)
            for i in range(N_STATE):
                tmp[i] = s[i] + h2 * k1[i]
            k2 = deriv(tmp, lx, ly, rx, ry, x_d, y_d)
            for i in range(N_STATE):
                tmp[i] = s[i] + h2 * k2[i]
            k3 = deriv(tmp, lx, ly, rx, ry, x_d, y_d)
            for i in range(N_STATE):
                tmp[i] = s[i] + dt * k3[i]
            k4 = deriv(tmp, lx, ly, rx, ry, x_d, y_d)
            for i in range(N_STATE):
                s[i] = s[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        if keep:
            rec[n_steps, 0] = s[2]
            rec[n_steps, 1] = s[8]
        return s

    _NUMBA["run"] = run
    return run


def run_numba(n_steps: int, dt: float = DT, record: bool = False):
    """As `run_python`, compiled with numba; `record` gives (t, z, psi) arrays."""
    run = numba_runner()
    rec = np.zeros((n_steps + 1 if record else 0, 2))
    s = run(n_steps, dt, np.array(SCRIPT), np.array(initial_state()), rec)
    if record:
        return s, (np.arange(n_steps + 1) * dt, rec[:, 0], rec[:, 1])
    return s


# -- numpy: N instances at once ----------------------------------------------------------------------


def derivatives_batch(S, left_x, left_y, right_x, right_y, x_d, y_d):
    """`derivatives` for a batch: S is (18, N), x_d and y_d (N,); the sticks are the same
    for every instance (one script), so the hold/stick choice is a Python branch."""
    x, y, z, vx, vy, vz, phi, theta, psi, p, q, r, w1, w2, w3, w4, psi_d, z_d = S
    speed = np.sqrt(vx * vx + vy * vy + vz * vz)
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    psi_dot_d = YAW_RATE_MAX * left_x
    z_dot_d = CLIMB_RATE_MAX * left_y
    a3 = K1_Z * (z_d - z) + K2_Z * (z_dot_d - vz)                       # eq. (16)
    thrust_d = (M * (G + a3) + KD * speed * vz) / (cth * cphi)          # eq. (10)
    if right_x != 0.0 or right_y != 0.0:
        theta_d = np.full_like(x, TILT_MAX * right_x)
        phi_d = np.full_like(x, TILT_MAX * right_y)
    else:
        at_x = K1_X * (x_d - x) - K2_X * vx + KD / M * speed * vx
        at_y = K1_Y * (y_d - y) - K2_Y * vy + KD / M * speed * vy
        at_z = a3 + G + KD / M * speed * vz
        theta_d = np.arctan((at_x * cpsi + at_y * spsi) / at_z)                                   # (13)
        phi_d = np.arcsin((at_x * spsi - at_y * cpsi) / np.sqrt(at_x * at_x + at_y * at_y + at_z * at_z))  # (15)
    theta_d = np.minimum(np.maximum(theta_d, -TILT_MAX), TILT_MAX)
    phi_d = np.minimum(np.maximum(phi_d, -TILT_MAX), TILT_MAX)
    tau_phi = (IZ - IY) * q * r + IX * (K1_PHI * (phi_d - phi) - K2_PHI * p)                  # eq. (11)
    tau_theta = (IX - IZ) * p * r + IY * (K1_THETA * (theta_d - theta) - K2_THETA * q)
    tau_psi = (IY - IX) * p * q + IZ * (K1_PSI * (psi_d - psi) + K2_PSI * (psi_dot_d - r))
    t_, ph, th, ps = C_T * thrust_d, C_PHI * tau_phi, C_THETA * tau_theta, C_PSI * tau_psi   # eq. (9)
    o1 = np.sqrt(np.maximum(t_ + ph - th - ps, 0.0))
    o2 = -np.sqrt(np.maximum(t_ + ph + th + ps, 0.0))
    o3 = np.sqrt(np.maximum(t_ - ph + th - ps, 0.0))
    o4 = -np.sqrt(np.maximum(t_ - ph - th + ps, 0.0))
    out = np.empty_like(S)
    out[12] = (OMEGA_IDLE * (U_FB * w1 + U_FF * o1) - w1) / TC                                # (18), (8)
    out[13] = (OMEGA_IDLE * (U_FB * w2 + U_FF * o2) - w2) / TC
    out[14] = (OMEGA_IDLE * (U_FB * w3 + U_FF * o3) - w3) / TC
    out[15] = (OMEGA_IDLE * (U_FB * w4 + U_FF * o4) - w4) / TC
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4                                      # eq. (3)
    thrust = K * (s1 + s2 + s3 + s4)
    t_phi = K * LY * (s1 + s2 - s3 - s4)
    t_theta = K * LX * (-s1 + s2 + s3 - s4)
    t_psi = -B * (w1 * np.abs(w1) + w2 * np.abs(w2) + w3 * np.abs(w3) + w4 * np.abs(w4))
    drag = KD * speed                                                                          # eq. (5)
    out[0:3] = S[3:6]
    out[3] = ((spsi * sphi + cpsi * sth * cphi) * thrust - drag * vx) / M                     # eq. (7)
    out[4] = ((-cpsi * sphi + spsi * sth * cphi) * thrust - drag * vy) / M
    out[5] = (cth * cphi * thrust - M * G - drag * vz) / M
    out[6:9] = S[9:12]
    out[9] = ((IY - IZ) * q * r + t_phi) / IX
    out[10] = ((IZ - IX) * p * r + t_theta) / IY
    out[11] = ((IX - IY) * p * q + t_psi) / IZ
    out[16] = psi_dot_d
    out[17] = z_dot_d
    return out


def run_numpy(n_steps: int, n: int, dt: float = DT, keep: bool = False) -> np.ndarray:
    """`n_steps` RK4 steps of N = `n` identical instances; returns the final state (18, N).
    With `keep`, the state at the start and after every step is kept in a (steps + 1, 18, N)
    table, as a run records its rows (what keeping traces costs a hand-written loop: the copies
    and the fresh memory), and that table is returned (its last row the final state)."""
    S = np.repeat(np.array(initial_state())[:, None], n, axis=1)
    kept = np.empty((n_steps + 1, len(S), n)) if keep else None
    h2, h6 = 0.5 * dt, dt / 6.0
    row, last = 0, len(SCRIPT) - 1
    x_d = np.zeros(n)
    y_d = np.zeros(n)
    for k in range(n_steps):
        t = k * dt
        while row < last and t >= SCRIPT[row + 1][0] - JUMP_TOL * max(1.0, SCRIPT[row + 1][0]):
            row += 1
        _, lx, ly, rx, ry = SCRIPT[row]
        if rx != 0.0 or ry != 0.0:
            x_d, y_d = S[0].copy(), S[1].copy()
        k1 = derivatives_batch(S, lx, ly, rx, ry, x_d, y_d)
        k2 = derivatives_batch(S + h2 * k1, lx, ly, rx, ry, x_d, y_d)
        k3 = derivatives_batch(S + h2 * k2, lx, ly, rx, ry, x_d, y_d)
        k4 = derivatives_batch(S + dt * k3, lx, ly, rx, ry, x_d, y_d)
        if kept is not None:
            kept[k] = S
        S = S + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    if kept is not None:
        kept[n_steps] = S
        return kept
    return S
