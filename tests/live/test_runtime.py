"""The live runtime without a server: pacing, host inputs at step boundaries, commands,
failsafe, faults, flights, the stick trace and the exact replay."""
from __future__ import annotations

import time

import numpy as np
import pytest

from blockrun.engine import DiagramError, compile
from blockrun.engine.app.live.runtime import LiveRuntime
from blockrun.engine.app.live.stepping import BoundaryRows, replay
from blockrun.engine.app.live.sticks import StickTrace, host_slots, read_trace
from blockrun.engine.output.recording import Recording


class HandClock:
    """A clock that moves only when the test moves it: pacing is checked against it exactly,
    whatever the machine's load (the real pace is measured by the live benchmark, not here)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@pytest.mark.parametrize("speed", [1.0, 4.0])
def test_pacing_takes_exactly_the_steps_due_by_the_clock_and_never_runs_ahead(simple, speed):
    clock = HandClock()
    rt = LiveRuntime(simple, speed=speed, failsafe_s=None, clock=clock).start()
    dt = rt.plan.dt
    try:
        for i in range(1, 41):  # 10 ms of clock at a time: never far enough behind to slip
            clock.now = i * 0.01
            due = int(clock.now * speed / dt + 1e-9)
            assert rt.wait_until(lambda: rt.k >= due, timeout=30), f"k = {rt.k}, due {due}"
        assert not rt.wait_until(lambda: rt.k > due, timeout=0.2), "no step before the clock says it is due"
        assert rt.k == due and not rt.behind
    finally:
        rt.stop()


def test_a_clock_jump_beyond_the_lag_slips_instead_of_bursting(simple):
    clock = HandClock()
    rt = LiveRuntime(simple, speed=1.0, failsafe_s=None, clock=clock).start()
    try:
        assert rt.wait_until(lambda: rt.state == "running", timeout=30)
        clock.now = 5.0  # five seconds at once (the machine stalled): the schedule slips
        assert rt.wait_until(lambda: rt.behind, timeout=30)
        k = rt.k
        assert k * rt.plan.dt < 5.0, "it does not run the whole debt in a burst"
        assert not rt.wait_until(lambda: rt.k > k + 1, timeout=0.2), "and then waits for the clock"
    finally:
        rt.stop()


def test_a_climb_stick_makes_the_quadcopter_rise(quad):
    rt = LiveRuntime(quad, speed=10.0, failsafe_s=None)
    assert rt.switched == ["joystick"] and [s.name for s in rt.slots] == ["joystick"]
    rt.start()
    try:
        rt.set_input("joystick", [0.0, 1.0, 0.0, 0.0])
        assert rt.wait_until(lambda: rt.t > 1.5, timeout=20)
        frame = rt.latest_frame
    finally:
        rt.stop()
    assert frame["values"]["z"] > 0.3 and frame["values"]["z_d"] > 0.5
    assert frame["inputs"] == {"joystick": [0.0, 1.0, 0.0, 0.0]}
    q = frame["quads"]["quad"]
    assert q["position"][2] == frame["values"]["z"] and len(q["angles"]) == 3 and len(q["omega"]) == 4
    trace = rt.flights[0].trace
    assert trace.rows[0] == (0, (0.0, 0.0, 0.0, 0.0)) and trace.rows[1][1] == (0.0, 1.0, 0.0, 0.0)


def test_pause_step_resume_reset_and_restart(simple):
    rt = LiveRuntime(simple, speed=10.0, failsafe_s=None).start(paused=True)
    try:
        assert rt.k == 0 and rt.state == "paused"
        rt.step()
        rt.step()
        assert rt.k == 2 and rt.state == "paused"
        rt.resume()
        assert rt.wait_until(lambda: rt.k > 100, timeout=10)
        rt.pause()
        k = rt.k
        assert not rt.wait_until(lambda: rt.k != k, timeout=0.1)   # paused: no steps
        rt.set_input("u", 2.0)
        rt.step()
        assert rt.latest_frame["inputs"] == {"u": 2.0}
        rt.reset()
        assert rt.k == 0 and len(rt.flights) == 2 and rt.flights[0].ended_by == "reset"
        with pytest.raises(DiagramError, match="no param 'gainz'"):
            rt.restart({"gainz": "3"})                             # the words of --set
        with pytest.raises(DiagramError, match="invalid expression"):
            rt.restart({"gain": "3 +"})
        with pytest.raises(DiagramError, match="top-level params"):
            rt.restart({"g.gain": "3"})
        assert len(rt.flights) == 2                                 # the flight went on
        rt.restart({"gain": "3 * 2"})
        assert len(rt.flights) == 3 and rt.flights[-1].overrides == {"gain": "3 * 2"}
        rt.step()
        rt.step()
        assert rt.latest_frame["values"]["g"] == 12.0               # u = 2 held, gain 6
        with pytest.raises(ValueError, match="speed must be"):
            rt.set_speed(20)
    finally:
        rt.stop()
    assert [f.ended_by for f in rt.flights] == ["reset", "restart", "stop"]


def test_inputs_are_checked(simple, quad):
    rt = LiveRuntime(quad)
    with pytest.raises(ValueError, match="no host input named 'stick'"):
        rt.set_input("stick", [0, 0, 0, 0])
    with pytest.raises(ValueError, match="takes 4 numbers"):
        rt.set_input("joystick", [0, 0])
    with pytest.raises(ValueError, match="finite"):
        rt.set_input("joystick", [0, float("nan"), 0, 0])
    rt.stop()


def test_failsafe_returns_the_inputs_to_neutral(simple):
    rt = LiveRuntime(simple, speed=1.0, failsafe_s=0.2).start()
    try:
        rt.set_input("u", 1.0)
        assert rt.wait_until(lambda: rt.latest_frame and rt.latest_frame["inputs"]["u"] == 1.0, timeout=5)
        assert rt.wait_until(lambda: rt.failsafe_active, timeout=5)
        assert rt.wait_until(lambda: rt.latest_frame["inputs"]["u"] == 0.0, timeout=5)
        rt.set_input("u", 0.5)                                        # contact again
        assert not rt.failsafe_active
        assert rt.wait_until(lambda: rt.latest_frame["inputs"]["u"] == 0.5, timeout=5)
        rt.release()                                                  # the controller disconnected
        assert rt.wait_until(lambda: rt.latest_frame["inputs"]["u"] == 0.0, timeout=5)
    finally:
        rt.stop()


def test_a_nan_pauses_in_fault_and_reset_recovers(nan_diagram):
    rt = LiveRuntime(nan_diagram, speed=4.0, failsafe_s=None).start()
    try:
        assert rt.wait_until(lambda: rt.state == "fault", timeout=10)
        fault = rt.fault
        assert fault["block"] == "root" and fault["port"] == "out" and fault["step"] == 51
        assert abs(fault["t"] - 0.051) < 1e-12 and "NaN" in fault["message"]
        with pytest.raises(ValueError, match="reset or restart"):
            rt.resume()
        assert rt.flights[0].status == "failed"
        rt.reset()
        assert len(rt.flights[0].recording) == 51                     # rows 0..50 kept
        assert rt.state == "paused" and rt.k == 0 and rt.fault is None
        rt.restart({"t_fault": "10"})
        rt.resume()
        assert rt.wait_until(lambda: rt.t > 0.2, timeout=10) and rt.state == "running"
    finally:
        rt.stop()


def test_the_behind_flag_and_slip_when_a_step_is_too_slow(simple, monkeypatch):
    """A backend slower than the schedule: 'behind' is set, rtf < speed, and the schedule slips
    (simulated time is not burst ahead to catch up)."""
    rt = LiveRuntime(simple, speed=10.0, failsafe_s=None)
    slow_run = rt.sim.run

    def run(*a, **kw):
        time.sleep(0.03)          # 30 ms per tick for at most 20 ms of schedule
        return slow_run(*a, **kw)
    monkeypatch.setattr(rt.sim, "run", run)
    rt.start()
    try:
        assert rt.wait_until(lambda: rt.behind, timeout=10)
        assert rt.wait_until(lambda: rt.rtf is not None and rt.rtf < 9.0, timeout=10)
        assert rt.flights[0].behind_episodes == 1 and rt.flights[0].slipped_s > 0
    finally:
        rt.stop()


# -- boundary rows and the replay ------------------------------------------------------------------------


def test_boundary_rows_keep_one_row_per_step_the_later_one(simple):
    plan = compile(simple)
    rec = Recording(plan)
    rows = BoundaryRows(rec)
    rows.extend([0.0, 0.001], np.ones((2, 1, 2)))
    rows.extend([0.001, 0.002], np.full((2, 1, 2), 2.0))     # step 1 again: replaces the held row
    rows.append(0.003, [np.array([3.0]), np.array([3.0])])
    rows.flush()
    assert np.array_equal(rec.time, [0.0, 0.001, 0.002, 0.003])
    assert np.array_equal(rec["x"], [1.0, 2.0, 2.0, 3.0])


@pytest.mark.parametrize("backend", ["fused", "numba", "c"])
def test_a_flight_replays_bit_for_bit(quad, backend, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))   # numba's cache: not the user's
    rt = LiveRuntime(quad, speed=10.0, failsafe_s=None, backend=backend, t_end=1.0).start()
    try:
        for value in ([0.0, 0.7, 0.0, 0.0], [-0.5, 0.2, 0.1, 0.9], [0.0, 0.0, 0.0, 0.0]):
            rt.set_input("joystick", value)
            k = rt.k
            assert rt.wait_until(lambda: rt.k > k + 150, timeout=30)
        assert rt.wait_until(lambda: rt.state == "ended", timeout=30)
    finally:
        rt.stop()
    fl = rt.flights[0]
    assert fl.steps == 1000 and len(fl.trace.rows) >= 3
    from blockrun.engine.app.runner import simulation_for
    plan = compile(quad, params=fl.overrides)
    rec = Recording(plan)
    replay(simulation_for(plan, backend), fl.trace, fl.trace.end, rec)
    assert np.array_equal(fl.recording.table(), rec.table())
    assert np.array_equal(rec.time, np.arange(1001) * plan.dt)


def test_sticks_csv_round_trip_and_located_errors(quad, tmp_path):
    plan = compile(quad, params={"joystick.source": "input"})
    slots = host_slots(plan)
    trace = StickTrace(slots, [(0, (0.0, 0.0, 0.0, 0.0)), (17, (0.1, -0.25, 1 / 3, 0.0))], end=40)
    path = tmp_path / "sticks.csv"
    trace.write(path)
    back = read_trace(path, slots)
    assert back.rows == trace.rows + [(40, trace.rows[-1][1])] and back.end == 40
    cases = {
        "step,joystick.left_x,joystick.LEFT_y,joystick.right_x,joystick.right_y\n0,0,0,0,0\n":
            ("1:22", "column 3 is 'joystick.LEFT_y', expected 'joystick.left_y'"),
        "step,joystick.left_x,joystick.left_y,joystick.right_x,joystick.right_y\n0,0,0,0\n":
            ("2:1", "row has 4 values for 5 columns"),
        "step,joystick.left_x,joystick.left_y,joystick.right_x,joystick.right_y\n0,0,0,0,0\n5,0,x,0,0\n":
            ("3:5", "joystick.left_y = 'x' is not a finite number"),
        "step,joystick.left_x,joystick.left_y,joystick.right_x,joystick.right_y\n0,0,0,0,0\n0,0,0,0,0\n":
            ("3:1", "step 0 is not after the previous row's step 0"),
        "step,joystick.left_x,joystick.left_y,joystick.right_x,joystick.right_y\n3,0,0,0,0\n":
            ("2:1", "expected step 0"),
        "step,joystick.left_x,joystick.left_y,joystick.right_x,joystick.right_y\n0,0,nan,0,0\n":
            ("2:5", "is not a finite number"),
        "": ("1:1", "sticks file is empty"),
    }
    for text, (where, words) in cases.items():
        path.write_text(text)
        with pytest.raises(DiagramError) as err:
            read_trace(path, slots)
        assert f"{path}:{where}: error: " in err.value.format() and words in err.value.format(), err.value.format()
