"""diagrams/quad_fl_sensors.yaml: the horizontal Kalman filter (GPS and accelerometer) against
the GPS alone, on the same noise (one batch, fused backend)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from blockrun.engine import FusedSimulation, compile, load

DIAGRAM = Path(__file__).resolve().parents[2] / "diagrams" / "quad_fl_sensors.yaml"


def test_the_horizontal_filter_beats_the_gps_alone_on_the_same_noise():
    # 3 s: hover, then the climb; both instances fly on their estimates with the same seeds
    batch = [{"horizontal_filter": 1}, {"horizontal_filter": 0}]
    rec = FusedSimulation(compile(load(DIAGRAM), batch=batch, t_end=3.0)).run()
    err = np.hypot(rec["x_est"] - rec["x"], rec["y_est"] - rec["y"])     # (steps, 2)
    rms = np.sqrt(np.mean(err[rec.time >= 1.0] ** 2, axis=0))
    # the GPS alone errs by its noise, 2.12 m per axis (3.0 m in the plane, about 1.9 m over
    # these 10 fixes); the filter averages the fixes through the accelerometer
    assert 1.0 < rms[1] < 4.5
    assert rms[0] < 0.5 * rms[1]
    # the GPS-only instance reads the fixes themselves: a step at each fix, held in between
    held = rec["x_est"][:, 1]
    assert np.all(held[(rec.time > 0.1) & (rec.time < 0.3)] == held[rec.time > 0.1][0])
