#!/usr/bin/env python3
"""Measure how much the real sensors degrade the Figure 4 flight (the table in docs/sensors.md).

    python tools/sensor_degradation.py                       # 8 seeds
    python tools/sensor_degradation.py --seeds 16            # the table in docs/sensors.md
    python tools/sensor_degradation.py --seeds 16 --gps-only # the same without the horizontal filter
    python tools/sensor_degradation.py --seeds 3 --t-end 5

Flies diagrams/quad_fl_sensors.yaml as one batch on the fused backend: instance 0 on the true
states (``use_estimates: 0``: ideal sensors), then one instance per noise seed on the estimates. For
each seeded flight it prints the RMS over the 25 s of the differences from the ideal flight:
altitude z, yaw psi (wrapped) and horizontal position |(x, y)|; the RMS of the horizontal
estimate's error |(x_est - x, y_est - y)|; and the RMS and largest attitude-estimate errors
(estimated minus true phi, theta, psi); then the mean and the spread over the seeds.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from blockrun.engine import FusedSimulation, compile, load

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "quad_fl_sensors.yaml"


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a * a)))


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


def measure(seeds: int, t_end: float | None = None, horizontal_filter: int = 1) -> list[dict[str, float]]:
    """One row per seed: the RMS differences from the ideal flight and the estimate errors
    (`horizontal_filter` 0: x and y from the GPS alone, without the Kalman filter)."""
    batch = [{"use_estimates": 0}] + [{"seed": 10 * s, "horizontal_filter": horizontal_filter}
                                      for s in range(seeds)]
    # the fused backend's batch code: the interpreter's numbers (the noise bit for bit, the
    # attitude estimator's trigonometry within its declared ulp), about 20 times faster
    rec = FusedSimulation(compile(load(DIAGRAM), batch=batch, t_end=t_end)).run()
    c = {name: rec.column(name) for name in ("x", "y", "z", "psi", "phi", "theta", "phi_est", "theta_est",
                                             "psi_est", "x_est", "y_est")}
    rows = []
    for i in range(1, len(batch)):
        att = np.stack([c["phi_est"][:, i] - c["phi"][:, i], c["theta_est"][:, i] - c["theta"][:, i],
                        _wrap(c["psi_est"][:, i] - c["psi"][:, i])], axis=1)
        rows.append({"seed": 10.0 * (i - 1),
                     "z_rms": _rms(c["z"][:, i] - c["z"][:, 0]),
                     "psi_rms_deg": float(np.degrees(_rms(_wrap(c["psi"][:, i] - c["psi"][:, 0])))),
                     "horizontal_rms": _rms(np.hypot(c["x"][:, i] - c["x"][:, 0], c["y"][:, i] - c["y"][:, 0])),
                     "horizontal_estimate_rms": _rms(np.hypot(c["x_est"][:, i] - c["x"][:, i],
                                                              c["y_est"][:, i] - c["y"][:, i])),
                     "attitude_rms_deg": float(np.degrees(_rms(att))),
                     "attitude_max_deg": float(np.degrees(np.max(np.abs(att))))})
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=8, help="number of noise seeds (default 8)")
    ap.add_argument("--t-end", type=float, default=None, help="end time [s] (default: the diagram's 25 s)")
    ap.add_argument("--gps-only", action="store_true", help="x and y from the GPS alone (horizontal_filter: 0)")
    args = ap.parse_args()
    start = time.perf_counter()
    rows = measure(args.seeds, args.t_end, 0 if args.gps_only else 1)
    keys = ["z_rms", "psi_rms_deg", "horizontal_rms", "horizontal_estimate_rms", "attitude_rms_deg",
            "attitude_max_deg"]
    print("| seed | RMS z [m] | RMS psi [deg] | RMS horizontal [m] | horizontal estimate error RMS [m] "
          "| attitude estimate RMS [deg] | max [deg] |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['seed']:.0f} | " + " | ".join(f"{r[k]:.3f}" for k in keys) + " |")
    mean = {k: np.mean([r[k] for r in rows]) for k in keys}
    std = {k: np.std([r[k] for r in rows]) for k in keys}
    print("| mean ± std | " + " | ".join(f"{mean[k]:.3f} ± {std[k]:.3f}" for k in keys) + " |")
    print(f"({len(rows)} seeds, {time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
