"""Make the figures of docs/quadcopter.md from a real run of diagrams/quad_fl.yaml.

    /tmp/venv/bin/python docs/figures/make_quad_figures.py [--t-end T]

Runs the default scenario (the paper's Figure 4 sequence) once, writes five PNG files next
to this script and prints the numbers quoted in docs/quadcopter.md (final yaw, peak speed,
altitude deviation, attitude overshoot, largest voltage, smallest radicand, run time).
This is a documentation tool: the tests never import it (they check the same numbers
against theory in tests/diagrams/test_quad_fl.py).
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from blockrun.engine import Simulation, compile, load_text  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DIAGRAM = ROOT / "diagrams" / "quad_fl.yaml"

# Controller signals outside the diagram's `record`, added as extra columns for the figures.
EXTRA = {"radicand": "controller.rotors.radicand", "x_hold": "controller.horizontal.x_d",
         "y_hold": "controller.horizontal.y_d", "thrust": "controller.thrust"}

PHASES = [(1.0, 3.0, "climb"), (6.0, 9.0, "yaw"), (12.0, 15.0, "tilt")]


def run(t_end: float | None):
    lines = DIAGRAM.read_text(encoding="utf-8").splitlines()
    i = lines.index("record:")
    text = "\n".join(lines[:i + 1] + [f"  {k}: {v}" for k, v in EXTRA.items()] + lines[i + 1:]) + "\n"
    plan = compile(load_text(text, str(DIAGRAM), base_dir=DIAGRAM.parent), t_end=t_end)
    sim = Simulation(plan)
    t0 = time.perf_counter()
    rec = sim.run()
    return rec, time.perf_counter() - t0, plan.n_steps


def shade(ax) -> None:
    for a, b, label in PHASES:
        ax.axvspan(a, b, color="0.92", zorder=0)
    ax.grid(True, lw=0.4, alpha=0.6)


def label_phases(ax) -> None:
    lo, hi = ax.get_ylim()
    for a, b, label in PHASES:
        ax.text((a + b) / 2, hi - 0.06 * (hi - lo), label, ha="center", va="top", fontsize=8, color="0.4")


def fig_position(rec, out: Path) -> None:
    t = rec.time
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax = axs[0]
    ax.plot(t, rec["z"], label="z")
    ax.plot(t, rec["z_d"], "--", label="z_d (left stick)")
    ax.set_ylabel("altitude [m]")
    ax.legend(loc="lower right")
    shade(ax)
    label_phases(ax)
    ax = axs[1]
    ax.plot(t, rec["x"], label="x", color="C0")
    ax.plot(t, rec["y"], label="y", color="C1")
    ax.plot(t, rec["x_hold"], "--", color="C0", lw=1, label="x_d (position hold)")
    ax.plot(t, rec["y_hold"], "--", color="C1", lw=1, label="y_d (position hold)")
    ax.set_ylabel("horizontal position [m]")
    ax.set_xlabel("t [s]")
    ax.legend(loc="upper left", fontsize=8)
    shade(ax)
    fig.suptitle("quad_fl.yaml: position and set points")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def fig_attitude(rec, out: Path) -> None:
    t = rec.time
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, name, desc in zip(axs, ("phi", "theta", "psi"), ("about X_B", "about Y_B", "yaw, about Z")):
        ax.plot(t, np.degrees(rec[name]), label=name)
        ax.plot(t, np.degrees(rec[name + "_d"]), "--", label=name + "_d")
        ax.set_ylabel(f"{name} [deg]\n({desc})")
        ax.legend(loc="best", fontsize=8)
        shade(ax)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle("attitude and desired angles (phi: the paper's 'pitch', theta: its 'roll')")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def fig_rotors(rec, out: Path, omega_hover: float) -> None:
    t = rec.time
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i in range(1, 5):
        axs[0].plot(t, rec[f"omega{i}"], lw=1, label=f"Omega_{i}")
        axs[1].plot(t, np.abs(rec[f"omega{i}"]), lw=1, label=f"|Omega_{i}|")
    for s in (1, -1):
        axs[0].axhline(s * omega_hover, color="k", lw=0.5, ls=":")
    axs[1].axhline(omega_hover, color="k", lw=0.5, ls=":", label="hover 248.4")
    axs[0].set_ylabel("signed speed [rad/s]")
    axs[1].set_ylabel("|speed| [rad/s]")
    axs[1].set_xlabel("t [s]")
    axs[0].legend(loc="center right", fontsize=8, ncol=2)
    axs[1].legend(loc="upper right", fontsize=8, ncol=3)
    for ax in axs:
        shade(ax)
    fig.suptitle("rotor speeds (rotors 1, 3 spin positive, 2, 4 negative)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def fig_voltages(rec, out: Path) -> None:
    t = rec.time
    fig, ax = plt.subplots(figsize=(8, 4))
    for i in range(1, 5):
        ax.plot(t, rec[f"u{i}"], lw=1, label=f"U_{i}")
    for s in (1, -1):
        ax.axhline(s, color="r", lw=0.7, ls=":")
    ax.text(25.0, 1.05, "idle voltage |U| = 1", color="r", ha="right", va="bottom", fontsize=8)
    ax.set_ylabel("normalized voltage U [-]")
    ax.set_xlabel("t [s]")
    ax.legend(loc="lower left", fontsize=8, ncol=4)
    shade(ax)
    fig.suptitle("motor voltages, eq. (18), no voltage limit (as in the paper)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def fig_top_view(rec, out: Path) -> None:
    t = rec.time
    x, y, psi = rec["x"], rec["y"], rec["psi"]
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(x, y, lw=1.2, label="path")
    for tt, mk, lab in ((12.0, "o", "t = 12 s: tilt starts"), (15.0, "s", "t = 15 s: released"),
                        (t[-1], "^", f"t = {t[-1]:g} s")):
        k = int(np.argmin(np.abs(t - tt)))
        ax.plot(x[k], y[k], mk, label=lab)
    ax.plot(rec["x_hold"][-1], rec["y_hold"][-1], "k+", ms=12, mew=2, label="hold point x_d, y_d")
    after = t > 15.0
    k = int(np.flatnonzero(after)[np.argmax(np.hypot(x[after] - rec["x_hold"][-1], y[after] - rec["y_hold"][-1]))])
    ax.plot(x[k], y[k], "x", color="C3", ms=9, mew=2,
            label=f"t = {t[k]:.2f} s: stops, then returns on the same line")
    for tt in np.arange(12.0, t[-1] + 1e-9, 1.0):  # body -Y_B: the tilt's direction for phi > 0
        k = int(np.argmin(np.abs(t - tt)))
        ax.annotate("", xy=(x[k] + math.sin(psi[k]), y[k] - math.cos(psi[k])), xytext=(x[k], y[k]),
                    arrowprops=dict(arrowstyle="->", color="0.5", lw=0.8))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title("top view (grey arrows: body -Y_B, 1 m, every second)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def summary(rec, wall: float, steps: int) -> None:
    t = rec.time
    tilt = (t >= 12.0) & (t < 15.0)
    speed = np.hypot(rec["vx"], rec["vy"])
    u = np.abs(np.stack([rec[f"u{i}"] for i in range(1, 5)], axis=1))
    r = rec["radicand"]
    phi = np.degrees(rec["phi"][tilt])
    print(f"run: {steps} steps in {wall:.1f} s ({1e3 * wall / steps:.2f} ms per step)")
    print(f"final yaw psi({t[-1]:g}) = {math.degrees(rec['psi'][-1]):.2f} deg")
    print(f"peak horizontal speed {speed.max():.2f} m/s at t = {t[speed.argmax()]:.3f} s; "
          f"{speed[-1]:.2f} m/s at the end")
    print(f"altitude during the tilt [12, 15): max |z - 1| = {1e3 * np.abs(rec['z'][tilt] - 1).max():.2f} mm")
    print(f"phi peak {phi.max():.2f} deg at t = {t[tilt][phi.argmax()]:.3f} s "
          f"({100 * (phi.max() / 30 - 1):.1f} % overshoot)")
    print(f"largest |U| = {u.max():.3f} at t = {t[u.max(axis=1).argmax()]:.3f} s")
    print(f"smallest radicand {r.min():.0f} rad^2/s^2 at t = {t[r.min(axis=1).argmin()]:.3f} s "
          f"({'none negative' if r.min() > 0 else 'NEGATIVE radicands occur'})")
    print(f"hold point ({rec['x_hold'][-1]:.3f}, {rec['y_hold'][-1]:.3f}) m; "
          f"position at the end ({rec['x'][-1]:.2f}, {rec['y'][-1]:.2f}) m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=None, help="end time [s] (default: the diagram's)")
    args = ap.parse_args()
    rec, wall, steps = run(args.t_end)
    omega_hover = math.sqrt(5.0 * 9.8 / (4 * 1.9851e-4))
    fig_position(rec, HERE / "quad_position.png")
    fig_attitude(rec, HERE / "quad_attitude.png")
    fig_rotors(rec, HERE / "quad_rotor_speeds.png", omega_hover)
    fig_voltages(rec, HERE / "quad_voltages.png")
    fig_top_view(rec, HERE / "quad_top_view.png")
    summary(rec, wall, steps)


if __name__ == "__main__":
    main()
