"""quad_track.yaml and quad_flip.yaml (#12 item 2): the SE(3) tracking controller of Lee, Leok
and McClamroch (2010) flies the rigid body around a figure-eight past 45 degrees of bank with a
position error RMS under 0.1 m after the first lap, and a scripted flip turns 360 degrees and
recovers. Each diagram runs once (module-scoped fixtures) on the fused backend."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import DiagramError, compile, load
from blockrun.engine.backends.fused import FusedSimulation as Simulation

DIAGRAMS = Path(__file__).resolve().parents[2] / "diagrams"
G = 9.8


@pytest.fixture(scope="module")
def diagram():
    return load(DIAGRAMS / "quad_track.yaml")


@pytest.fixture(scope="module")
def track(diagram):
    return Simulation(compile(diagram)).run()


@pytest.fixture(scope="module")
def flip():
    return Simulation(compile(load(DIAGRAMS / "quad_flip.yaml"))).run()


def first_lap_end(diagram) -> float:
    # the figure-eight's parameter s = 2 pi (t - ramp / 2) / period after the speed ramp: one
    # lap (s = 2 pi) ends at period + ramp / 2
    period, ramp = (float(diagram.params[k]) for k in ("period", "ramp"))
    return period + ramp / 2


def test_position_error_rms_after_the_first_lap_is_under_a_decimetre(track, diagram):
    t_lap = first_lap_end(diagram)
    after = track.time >= t_lap
    assert track.time[-1] >= t_lap + float(diagram.params["period"]) - 1e-9  # a whole lap measured
    rms = math.sqrt(np.mean(track["error"][after] ** 2))
    assert rms < 0.1  # the target
    assert rms < 0.01  # measured 3.5 mm: the feedforward of jerk (Omega_d) and drag at work
    assert track["error"].max() < 0.1  # during the first lap, speed-up included
    np.testing.assert_allclose(track["z"], float(diagram.params["z0"]), atol=0.01)


def test_the_figure_eight_needs_and_gets_more_than_45_degrees_of_bank(track):
    # the reference itself asks for it: tilt of F = m (a_d + g e3) from the vertical
    ax = np.gradient(np.gradient(track["x_d"], track.time), track.time)
    ay = np.gradient(np.gradient(track["y_d"], track.time), track.time)
    needed = np.degrees(np.arctan2(np.hypot(ax, ay), G)).max()
    assert needed > 45.0
    bank = np.degrees(track["tilt"]).max()
    assert bank > 45.0  # measured 51.7 degrees
    assert bank == pytest.approx(needed, abs=2.0)


def test_the_flip_turns_360_degrees_and_recovers(flip):
    roll = np.degrees(flip["roll_total"])
    assert roll.max() > 360.0  # a whole turn about X_B (measured 372: the recovery overshoots)
    assert roll[-1] == pytest.approx(360.0, abs=0.5)  # and back to level: once round, not back
    assert np.degrees(flip["tilt"]).max() > 175.0  # upside down on the way
    assert np.degrees(flip["tilt"][-1]) < 0.5
    z0 = flip["z"][0]
    start = np.searchsorted(flip.time, 1.0)
    lost = z0 - flip["z"][start:].min()
    assert 0.0 < lost < 0.3  # measured 0.09 m below the hover height
    assert flip["z"][-1] == pytest.approx(z0, abs=0.01)
    assert abs(flip["y"][-1]) < 0.01 and abs(flip["x"][-1]) < 0.01


def test_rotor_speeds_straight_from_the_controller_form_an_algebraic_loop(tmp_path):
    # why vehicle.yaml has motors: the rigid body's omega input has direct feedthrough
    # (specific_force), so ideal rotors wired from a controller that reads its outputs loop
    shutil.copytree(DIAGRAMS, tmp_path / "diagrams")
    vehicle = tmp_path / "diagrams" / "quad_track" / "vehicle.yaml"
    text = vehicle.read_text()
    assert text.count("    inputs: [motors]\n") == 1
    vehicle.write_text(text.replace("    inputs: [motors]\n", "    inputs: [rotors.omega_star]\n"))
    with pytest.raises(DiagramError, match="algebraic loop: .*vehicle.body.omega -> vehicle.body.position"):
        compile(load(tmp_path / "diagrams" / "quad_track.yaml"))
