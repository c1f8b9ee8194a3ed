"""The flagship quadcopter diagram (diagrams/quad_fl.yaml) in closed loop, against theory.

The scenario is the paper's Figure 4 sequence: climb at 0.5 m/s over [1, 3) s to z_d = 1 m,
yaw at -45 deg/s over [6, 9) s to psi_d = -135 deg, right stick forward over [12, 15) s
(phi_d = 30 deg), then release and hold position until t = 25 s.

A full run takes about 40 s on the interpreter, so each diagram variant runs once per module
(module-scoped fixtures) and tests that need less of the scenario use a shorter t_end.
Every bound below was measured first (the measured value is in the comment) and is justified
from the model, not fitted to the run.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm

from blockrun.engine import compile, load, load_text
from blockrun.engine.backends.fused import FusedSimulation as Simulation  # the fast backend; tests/engine/test_fused.py checks it against the interpreter
from blockrun.engine.app.cli import main

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"
FLAGSHIP = DIAGRAMS / "quad_fl.yaml"
COMPACT = DIAGRAMS / "quad_fl_compact.yaml"
IDEAL = DIAGRAMS / "tests" / "quad_fl_ideal_motors.yaml"
MOTOR_LOOP = DIAGRAMS / "tests" / "motor_loop.yaml"

COLUMNS = ("x y z phi theta psi vx vy vz omega1 omega2 omega3 omega4 "
           "u1 u2 u3 u4 z_d psi_d phi_d theta_d").split()

# Table 1 and Table 2 (SI units; Omega_idle from rpm, ERRATA 3)
M, G, K_LIFT, KD = 5.0, 9.8, 1.9851e-4, 0.1536
OMEGA_IDLE = 3246.0 * 2.0 * math.pi / 60.0
TC, K_M = 0.1, 200.0
K1_Z, K2_Z = 2.0, 10.0
K1_XY, K2_XY = 0.05, 0.75
K1_ATT, K2_ATT = 12.0, 4.0
OMEGA_HOVER = math.sqrt(M * G / (4.0 * K_LIFT))        # 248.414 rad/s
U_HOVER = OMEGA_HOVER / OMEGA_IDLE                       # 0.7308
DT = 1e-3

# Controller signals that are not in the diagram's `record`, recorded alongside for the tests.
EXTRA = {"radicand": "controller.rotors.radicand", "x_hold": "controller.horizontal.x_d",
         "y_hold": "controller.horizontal.y_d", "thrust": "controller.thrust",
         "omega_star": "controller.omega_star"}


def with_extra_records(path: Path, extra: dict[str, str]) -> str:
    """The diagram's text with more `record` columns: same blocks, same dynamics."""
    lines = path.read_text(encoding="utf-8").splitlines()
    i = lines.index("record:")
    return "\n".join(lines[:i + 1] + [f"  {k}: {v}" for k, v in extra.items()] + lines[i + 1:]) + "\n"


def run_flagship(params: dict | None = None, t_end: float | None = None, extra: bool = True):
    d = load_text(with_extra_records(FLAGSHIP, EXTRA if extra else {}), str(FLAGSHIP), base_dir=DIAGRAMS)
    return Simulation(compile(d, params=params, t_end=t_end)).run()


def idx(t: float) -> int:
    return int(round(t / DT))


def z_analytic(t: np.ndarray, k1: float, k2: float, motor_lag: float = 0.0) -> np.ndarray:
    """z(t) of e'' + k2 e' + k1 e = 0 (eqs. 10, 16) for the scenario's z_d ramp.

    z_d rises at 0.5 m/s over [1, 3) and z'_d is its derivative, so
    Z/Z_d = (k2 s + k1) / (s^2 + k2 s + k1). lsim interpolates the input linearly, which is
    exact for this piecewise-linear z_d (its knots lie on the grid). With `motor_lag` tau the
    thrust reaches the airframe through 1 / (tau s + 1), the linearized rotor loop of eq. (18).
    """
    z_d = np.clip((t - 1.0) * 0.5, 0.0, 1.0)
    den = [1.0, k2, k1] if motor_lag == 0.0 else [motor_lag, 1.0, k2, k1]
    _, y, _ = signal.lsim(([k2, k1], den), z_d, t)
    return y


@pytest.fixture(scope="module")
def flagship():
    """The full default scenario of quad_fl.yaml (plus the EXTRA controller signals)."""
    return run_flagship()


@pytest.fixture(scope="module")
def tilt(flagship):
    t = flagship.time
    return (t >= 12.0) & (t < 15.0)


# -- the scenario ------------------------------------------------------------------------------


def test_recorded_columns_are_the_documented_ones():
    plan = compile(load(FLAGSHIP), t_end=DT)
    assert [name for name, _ in plan.record] == COLUMNS
    rec = Simulation(plan).run()
    assert rec.header() == ["time"] + COLUMNS


def test_final_yaw_is_minus_135_degrees(flagship):
    # measured psi(25) = -135.16 deg: the yaw loop's slow pole (-0.21 1/s) still decays
    assert flagship.time[-1] == pytest.approx(25.0)
    assert math.degrees(flagship["psi"][-1]) == pytest.approx(-135.0, abs=1.0)
    assert math.degrees(flagship["psi_d"][-1]) == pytest.approx(-135.0, abs=1e-9)


def test_hover_at_the_start_and_in_the_final_steady_state(flagship):
    assert OMEGA_HOVER == pytest.approx(248.4, abs=0.05) and U_HOVER == pytest.approx(0.731, abs=5e-4)
    signs = [1, -1, 1, -1]  # rotors 1 and 3 spin positive, 2 and 4 negative (ERRATA 4)
    for i, s in enumerate(signs, start=1):
        w, u = flagship[f"omega{i}"], flagship[f"u{i}"]
        assert w[0] == pytest.approx(s * OMEGA_HOVER, rel=1e-12)
        assert u[0] == pytest.approx(s * U_HOVER, rel=1e-12)
        # at t = 25 the quadcopter drifts back at 0.7 m/s with small tilts: the hover thrust
        # changes by far less than 1e-4 (measured |omega| - omega_hover <= 2.2e-3 rad/s)
        assert w[-1] == pytest.approx(s * OMEGA_HOVER, rel=1e-4)
        assert u[-1] == pytest.approx(s * U_HOVER, rel=1e-4)
        assert np.abs(u[-1000:] - u[-1]).max() < 1e-4  # steady over the last second


# -- z against the analytic solution ------------------------------------------------------------


@pytest.mark.parametrize("k1, k2", [(K1_Z, K2_Z), (8.0, 6.0)], ids=["table2", "k1_8_k2_6"])
def test_z_follows_the_analytic_solution_with_ideal_motors(k1, k2):
    """With Omega = Omega* exactly, eq. (10) cancels the nonlinearity: z is linear in z_d."""
    d = load(IDEAL)
    assert "ElectricMotor" not in {b.type for b in d.blocks.values()}
    assert d.blocks["quad"].inputs[0].text == "controller.omega_star"
    rec = Simulation(compile(d, params={"k1_z": k1, "k2_z": k2}, t_end=8.0)).run()
    t = rec.time
    assert np.abs(rec["z_d"] - np.clip((t - 1.0) * 0.5, 0.0, 1.0)).max() < 1e-12
    # measured 1.5e-12 (Table 2) and 2.4e-13 (8, 6): RK4's error at dt = 1 ms
    assert np.abs(rec["z"] - z_analytic(t, k1, k2)).max() < 1e-6
    # the params really reach the controller: the two gain sets differ by centimetres
    other = (8.0, 6.0) if (k1, k2) == (K1_Z, K2_Z) else (K1_Z, K2_Z)
    assert np.abs(rec["z"] - z_analytic(t, *other)).max() > 0.04


def test_cli_gain_override_changes_z_as_theory_predicts(tmp_path, capsys):
    """`blockrun quad_fl.yaml --set k1_z=8 --set k2_z=6` with the real motors.

    The motors follow Omega* with the lag 1/k_m = 5 ms (eq. 18), so z is not exactly the
    ideal response: the stick jumps at t = 1 and 3 s change a3* by k2_z * 0.5 m/s, and the
    thrust arrives 5 ms late. The linear model with the thrust through 1/(s/k_m + 1) differs
    from the ideal response by 1.03 mm; the run is within 8.4e-5 m of that model, and within
    1.04 mm of the ideal one. The Table 2 response differs from the new one by 46 mm.
    """
    out = tmp_path / "run"
    assert main([str(FLAGSHIP), "--out", str(out), "--set", "k1_z=8", "--set", "k2_z=6",
                 "--t-end", "8", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    assert header == ["time"] + COLUMNS
    data = np.loadtxt(out / "signals.csv", delimiter=",", skiprows=1)
    t, z = data[:, 0], data[:, header.index("z")]
    assert t[-1] == pytest.approx(8.0)
    err_new = np.abs(z - z_analytic(t, 8.0, 6.0)).max()
    err_old = np.abs(z - z_analytic(t, K1_Z, K2_Z)).max()
    err_lag = np.abs(z - z_analytic(t, 8.0, 6.0, motor_lag=1.0 / K_M)).max()
    assert err_new < 2e-3
    assert err_old > 0.04
    assert err_new < 0.1 * err_old
    assert err_lag < 3e-4 and err_lag < 0.3 * err_new  # the motor lag explains the difference


def test_motor_loop_is_first_order_with_time_constant_1_over_k_m():
    """eq. (18) into eq. (8): Omega' = (Omega_idle U - Omega)/tc = k_m (Omega* - Omega)."""
    rec = Simulation(compile(load(MOTOR_LOOP))).run()
    t, w = rec.time, rec["omega"]
    dt, t_step, w0, step = 1e-5, 0.01, 248.4, 10.0
    k0 = int(round(t_step / dt))
    assert np.all(w[:k0 + 1] == w0)  # no motion before the step
    k = int(round((t_step + 1.0 / K_M) / dt))
    assert t[k] == pytest.approx(t_step + 1.0 / K_M)
    assert (w[k] - w0) / step == pytest.approx(1.0 - math.exp(-1.0), rel=1e-6)
    expected = w0 + step * (1.0 - np.exp(-K_M * (t[k0:] - t_step)))
    assert np.abs(w[k0:] - expected).max() < 1e-6 * step
    # the voltage kick of eq. (18): U jumps by tc k_m step / Omega_idle = 0.588 at the step
    assert rec["u"][k0] - rec["u"][k0 - 1] == pytest.approx(TC * K_M * step / OMEGA_IDLE, rel=1e-9)


# -- the tilt, eq. (7) ---------------------------------------------------------------------------


def test_tilt_accelerates_in_the_direction_of_eq_7(flagship, tilt):
    """phi > 0, theta = 0: thrust R e_z has the horizontal part (s_psi s_phi, -c_psi s_phi)."""
    assert np.all(flagship["theta_d"][tilt] == 0.0)
    assert np.all(flagship["phi_d"][tilt] == pytest.approx(math.radians(30.0)))
    psi_mean = flagship["psi"][tilt].mean()
    predicted = math.atan2(-math.cos(psi_mean), math.sin(psi_mean))
    k = idx(15.0)
    heading = math.atan2(flagship["vy"][k], flagship["vx"][k])
    diff = math.degrees((heading - predicted + math.pi) % (2 * math.pi) - math.pi)
    assert abs(diff) < 2.0  # measured 0.12 deg (psi drifts by 1.1 deg during the tilt)
    assert math.hypot(flagship["vx"][k], flagship["vy"][k]) > 5.0  # measured 10.9 m/s


def test_altitude_is_held_during_the_tilt(flagship, tilt):
    # eq. (10) divides by cos(phi) cos(theta): the thrust grows with the tilt and z stays put.
    # measured max |z - 1| = 2.7 mm on [12, 15), the remainder of the climb's slow mode
    assert np.abs(flagship["z"][tilt] - 1.0).max() < 5e-3


def test_attitude_loop_overshoots_as_its_damping_predicts(flagship, tilt):
    """k1 = 12, k2 = 4: zeta = 2 / sqrt(12) = 0.577, overshoot exp(-pi zeta / sqrt(1 - zeta^2))."""
    zeta = K2_ATT / (2.0 * math.sqrt(K1_ATT))
    wd = math.sqrt(K1_ATT) * math.sqrt(1.0 - zeta ** 2)
    peak_theory = 30.0 * (1.0 + math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta ** 2)))  # 33.26 deg
    phi = np.degrees(flagship["phi"][tilt])
    peak, t_peak = phi.max(), flagship.time[tilt][phi.argmax()]
    assert 31.0 < peak < 35.0  # measured 33.31 deg at t = 13.102 s
    assert peak == pytest.approx(peak_theory, abs=0.25)  # the 5 ms motor lag adds 0.05 deg
    assert t_peak - 12.0 == pytest.approx(math.pi / wd, abs=0.05)  # 1.111 s; measured 1.102 s


# -- release and position hold -------------------------------------------------------------------


def test_position_hold_target_is_the_position_at_release(flagship):
    t, xh, yh = flagship.time, flagship["x_hold"], flagship["y_hold"]
    before = t < 12.0
    assert np.all(xh[before] == 0.0) and np.all(yh[before] == 0.0)  # the start position
    after = t >= 15.0
    k_last = idx(15.0) - 1  # the last step with the stick deflected: TrackHold latches there
    assert np.all(xh[after] == flagship["x"][k_last]) and np.all(yh[after] == flagship["y"][k_last])
    k = idx(15.0)
    v = math.hypot(flagship["vx"][k], flagship["vy"][k])
    assert math.hypot(xh[k] - flagship["x"][k], yh[k] - flagship["y"][k]) <= 1.01 * v * DT
    assert math.hypot(xh[k], yh[k]) > 10.0  # measured 16.8 m from the start: it did move


def test_horizontal_speed_after_release(flagship):
    """After release the x/y error obeys e'' + k2_xy e' + k1_xy e = 0 (eq. 16, drag compensated)
    once phi_d is back inside the 30 deg limit: poles -0.074 and -0.676 1/s, so the quadcopter
    brakes, stops (the errors in x and y are proportional, the path is a straight line), and
    then creeps back towards the hold point on the slow pole."""
    t, vx, vy = flagship.time, flagship["vx"], flagship["vy"]
    speed = np.hypot(vx, vy)
    peak = speed.max()
    assert 10.0 < peak < 12.5 and 15.0 <= t[speed.argmax()] < 15.5  # measured 11.16 m/s at 15.19 s
    released = t > 15.0
    assert speed[released].min() < 0.02  # measured 2.4e-3 m/s at t = 18.15 s
    # the linear loop from the state at t = 20 s predicts v(25)
    xh, yh = flagship["x_hold"][-1], flagship["y_hold"][-1]
    k = idx(20.0)
    e = expm(np.array([[0.0, 1.0], [-K1_XY, -K2_XY]]) * 5.0)
    px = e @ [flagship["x"][k] - xh, vx[k]]
    py = e @ [flagship["y"][k] - yh, vy[k]]
    assert speed[-1] == pytest.approx(math.hypot(px[1], py[1]), rel=0.01)  # measured 0.02 %
    assert speed[-1] < 0.1 * peak  # measured 0.72 m/s, 6.5 % of the peak
    to_hold = np.array([xh - flagship["x"][-1], yh - flagship["y"][-1]])
    cosang = (vx[-1] * to_hold[0] + vy[-1] * to_hold[1]) / (speed[-1] * np.linalg.norm(to_hold))
    assert cosang > math.cos(math.radians(1.0))  # heading back to the hold point
    # the altitude stays held through the braking: measured 1.6 mm
    assert np.abs(flagship["z"][t >= 15.0] - 1.0).max() < 5e-3


# -- voltages and radicands ----------------------------------------------------------------------


def test_largest_voltage_is_the_climb_command_kick(flagship):
    """At t = 1 s the stick asks z'_d = 0.5 m/s: a3* jumps by k2_z * 0.5, T* = m (g + 5) = 74 N,
    Omega* = sqrt(T* / 4k) = 305.3 rad/s while Omega is still at hover, and eq. (18) asks
    U = ((1 - tc k_m) Omega_hover + tc k_m Omega*) / Omega_idle = 4.08: far above the idle
    voltage 1. The paper applies no limit (nor does the diagram)."""
    u = np.abs(np.stack([flagship[f"u{i}"] for i in range(1, 5)], axis=1))
    w_star = math.sqrt(M * (G + K2_Z * 0.5) / (4.0 * K_LIFT))
    u_kick = ((1.0 - TC * K_M) * OMEGA_HOVER + TC * K_M * w_star) / OMEGA_IDLE
    assert u.max() == pytest.approx(u_kick, rel=1e-9)
    assert flagship.time[u.max(axis=1).argmax()] == pytest.approx(1.0)
    assert np.abs(flagship["omega_star"]).max() == pytest.approx(w_star, rel=1e-9)


def test_no_negative_radicand_in_the_scenario(flagship):
    r = flagship["radicand"]
    assert r.shape == (len(flagship.time), 4)
    assert r.min() > 0.0  # measured 3.03e4 rad^2/s^2 (|Omega*| >= 174 rad/s), at t = 3 s
    # the torque columns of eq. (9) cancel in the sum of the radicands: k sum r_i = T*
    assert np.allclose(K_LIFT * r.sum(axis=1), flagship["thrust"], rtol=1e-12, atol=1e-9)


def test_fast_descent_command_gives_negative_radicands_clipped_to_zero():
    """ERRATA: T* < 0 when a3* < -g, e.g. left stick fully down (z'_d = -1 m/s > g / k2_z).
    From hover a3* = k2_z (-1) = -10 m/s^2, T* = m (g - 10) = -1 N: all four radicands are
    negative, and the visible clip in rotors.yaml commands zero rotor speed."""
    script = [[0.0, 0.0, 0.0, 0.0, 0.0], [0.5, 0.0, -1.0, 0.0, 0.0]]
    rec = run_flagship(params={"joystick.script": script}, t_end=0.6)
    k = idx(0.5)
    assert rec["thrust"][k] == pytest.approx(M * (G - K2_Z * 1.0), rel=1e-9)
    assert np.all(rec["radicand"][k] < 0.0)
    assert np.all(rec["omega_star"][k] == 0.0)
    assert np.all(rec["radicand"][:k] > 0.0)


# -- variants and options -------------------------------------------------------------------------


def test_compact_variant_gives_the_same_traces(flagship):
    compact = Simulation(compile(load(COMPACT))).run()
    assert len(compact.time) == len(flagship.time)
    for name in COLUMNS:
        assert np.abs(compact[name] - flagship[name]).max() <= 1e-9, name  # measured 1.1e-13


def test_small_angle_option_stays_close_to_the_exact_controller(flagship):
    """small_angle = 1 replaces atan u and asin u by u in eqs. (13), (15). They differ only in
    position hold: before the tilt the angles are ~0, after release asin u > u makes the
    exact controller brake harder (and the 30 deg clip bites at u = 0.5 instead of 0.524)."""
    approx = run_flagship(params={"small_angle": 1}, extra=False)
    t = approx.time
    before = t < 15.0
    for name in ("x", "y", "z", "phi", "theta", "psi"):
        assert np.abs(approx[name][before] - flagship[name][before]).max() < 1e-12, name  # measured 0
    pos = max(np.abs(approx[c] - flagship[c]).max() for c in ("x", "y"))
    assert 1e-3 < pos < 0.3  # measured 0.20 m; the quadcopter flies 31.7 m from the start
    assert np.abs(approx["z"] - flagship["z"]).max() < 1e-3  # measured 4.1e-5 m
    assert np.degrees(np.abs(approx["phi"] - flagship["phi"]).max()) < 1.5  # measured 0.89 deg
    assert np.degrees(np.abs(approx["psi"] - flagship["psi"]).max()) < 1e-6


def test_rotors_at_rest_drop_then_recover(flagship):
    """rotors_at_rest = 1: the rotors start at 0 rad/s, the quadcopter falls freely until the
    motors spin up (time constant 1/k_m; U reaches 14.6). The thrust shortfall, with thrust
    ~ (1 - e^{-k_m t})^2, integrates to a sink rate dv = 1.5 g / k_m = 0.074 m/s, which the z
    loop (poles p_s = -0.204, p_f = -9.80) turns into
    z(t) = -dv (e^{p_s t} - e^{p_f t}) / (p_s - p_f): a dip of 6.9 mm at t = 0.40 s, then a
    slow recovery on p_s (2.3 mm left at t = 6 s)."""
    rec = run_flagship(params={"rotors_at_rest": 1}, t_end=6.0, extra=False)
    t, z = rec.time, rec["z"]
    for i in range(1, 5):
        assert rec[f"omega{i}"][0] == 0.0
        # spun up after 10 time constants (a little above hover: the controller asks more thrust)
        assert abs(rec[f"omega{i}"][idx(0.05)]) == pytest.approx(OMEGA_HOVER, rel=0.05)
    p_f, p_s = sorted(np.roots([1.0, K2_Z, K1_Z]).real)
    dv = 1.5 * G / K_M

    def z_dip(tt: float) -> float:
        return -dv * (math.exp(p_s * tt) - math.exp(p_f * tt)) / (p_s - p_f)

    t_dip = math.log(p_f / p_s) / (p_s - p_f)
    assert z.min() == pytest.approx(z_dip(t_dip), rel=0.15)  # measured -7.0 mm (theory -6.9)
    assert t[z.argmin()] == pytest.approx(t_dip, abs=0.05)  # measured 0.394 s (theory 0.404)
    assert np.all(z[idx(1.1):] > 0.0)  # back above the start once the climb begins
    # the rest of the scenario is the default one plus the decaying dip: measured 2.28 mm
    assert z[-1] - flagship["z"][idx(6.0)] == pytest.approx(z_dip(6.0), rel=0.15)
