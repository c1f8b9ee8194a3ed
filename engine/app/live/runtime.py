"""The live runtime: a compiled diagram stepped at wall-clock pace, with host inputs from a
person (or a program), usable from Python without the web server.

    from blockrun.engine import load
    from blockrun.engine.app.live.runtime import LiveRuntime

    rt = LiveRuntime(load("diagrams/quad_fl.yaml"))    # its scripted Joystick becomes a host input
    rt.start()                                        # steps in its own thread, 1 s of sim per s
    rt.set_input("joystick", [0.0, 0.5, 0.0, 0.0])    # climb: applied at the next step boundary
    rt.wait_until(lambda: rt.t >= 3.0, timeout=10)
    rt.pause(); rt.set_speed(4.0); rt.resume()
    rt.stop()                                         # ends the flight; rt.flights[-1] has it

It is a client of the embedding API (`FusedSimulation` by default, `NumbaSimulation` with
``backend="numba"``, the interpreter with ``backend="interpreted"``): it owns pacing, host
inputs, the stick trace and frames; the backends do the stepping and the recording, with the
same `Recording` (and writers) as a batch run.

Pacing. Step k is due at wall time ``anchor + (k - k_anchor) * dt / speed``. Each tick of the
runtime's thread takes every step that is due (at most `MAX_BATCH_S` of schedule at a time),
then sleeps until the next one is due (at least `TICK_S`, so steps come in small batches).
A hiccup shorter than `LAG_S` is caught up; when the steps fall more than `LAG_S` behind
schedule, the schedule *slips*: it is re-anchored at the present, so simulated time falls behind
wall time instead of bursting ahead to catch up (what a pilot expects: the aircraft never
jumps), ``behind`` is set (and logged, and sent in frames and a status) until a whole second
passes without a slip. The real-time factor ``rtf`` (simulated seconds per wall second over the
last second) is always measured; while behind it is below ``speed``.

Host inputs (every top-level Inport and every host-driven block, e.g. a Joystick with source
'input') take the latest client values only between steps; every change is a row of the stick
trace (`StickTrace`), so `replay` repeats the flight bit for bit. Failsafe: `failsafe_s`
seconds without a client message (`set_input` or `ping`), or `release()` (the controlling client
disconnected), return every input to neutral (zeros for a joystick, an Inport's default).

A NaN/Inf or domain fault (`SimulationFault`) pauses the flight in state 'fault' with the block,
port and time; `reset` or `restart` starts a new flight. Each reset or restart ends the current
*flight* and begins the next (numbered from 1); a recorder (`blockrun.engine.app.live.flights`)
keeps each one.
"""
from __future__ import annotations

import collections
import logging
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from ...base.errors import SimulationFault
from ...output.recording import Recording
from .commands import Commands
from .frames import Frames
from .hostinputs import HostInputs
from .pacing import Pacing
from .stepping import BoundaryRows, advance
from .sticks import HostSlot, StickTrace, host_slots, live_overrides

log = logging.getLogger("blockrun.live")

SPEED_MIN, SPEED_MAX = 0.1, 10.0
STATES = ("running", "paused", "fault", "ended")


@dataclass
class Flight:
    """One flight: from the start (or a reset or restart) to the next reset, restart or stop."""

    number: int
    overrides: dict
    recording: Recording
    trace: StickTrace
    started: float                    # wall clock (time.time()) at the start
    speeds: list = field(default_factory=list)     # [{"step", "t", "speed"}] every speed set
    rtf: list = field(default_factory=list)        # one real-time factor per wall second running
    behind_episodes: int = 0
    slipped_s: float = 0.0            # simulated seconds the schedule slipped while behind
    status: str = "flying"            # then ok | failed
    ended_by: str = ""                # reset | restart | stop | t_end
    message: str = ""
    steps: int = 0
    wall_s: float = 0.0

    def live_info(self, backend: str, frame_hz: float, failsafe_s: float | None) -> dict:
        """The 'live' section of this flight's run.json."""
        r = [v for v in self.rtf if v is not None]
        return {
            "flight": self.number, "backend": backend, "ended_by": self.ended_by,
            "pacing": "wall clock x speed; slips (never bursts) when the diagram cannot keep up",
            "speeds": list(self.speeds), "frame_hz": frame_hz, "failsafe_s": failsafe_s,
            "rtf": {"min": min(r) if r else None, "mean": sum(r) / len(r) if r else None,
                    "max": max(r) if r else None, "samples": len(r)},
            "behind_episodes": self.behind_episodes, "slipped_s": round(self.slipped_s, 6),
            "wall_time_s": round(self.wall_s, 6),
        }


class LiveRuntime(Pacing, HostInputs, Commands, Frames):
    """A diagram flown live (see the module docstring). Thread-safe: every method may be called
    from any thread; the stepping happens in the runtime's own thread. Its pacing, host inputs,
    commands and messages are the parts of engine/app/live/{pacing,hostinputs,commands,frames}.py."""

    def __init__(self, diagram: Any, *, params: dict | None = None, backend: str = "fused",
                 speed: float = 1.0, frame_hz: float = 60.0, failsafe_s: float | None = 0.5,
                 t_end: float | None = None, dt: float | None = None, solver: str | None = None,
                 recorder: Any = None, switch_joysticks: bool = True,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """Compile `diagram` (a loaded `Diagram`) with `params` (as ``--set``); with
        `switch_joysticks` every Joystick with source 'script' becomes a host input (`switched`
        lists them). `t_end`: the flight ends there (state 'ended'); None: it goes on until
        stopped (the diagram's own t_end is not used). `recorder`: where flights go (see
        `blockrun.engine.app.live.flights.FlightRecorder`); None keeps them in memory (`flights`)."""
        self.diagram = diagram
        self.backend = backend
        self.frame_hz = float(frame_hz)
        self.failsafe_s = failsafe_s
        self.recorder = recorder
        self._clock = clock
        self._options = {"dt": dt, "solver": solver}
        self.t_end = t_end
        self._check_speed(speed)
        self.speed = float(speed)
        if switch_joysticks:
            self.base, self.switched = live_overrides(diagram, params, **self._options)
        else:
            self.base, self.switched = dict(params or {}), []
        self.overrides = dict(self.base)          # base plus every restart's params
        self.plan, self.sim = self._build(self.overrides)
        self.slots: list[HostSlot] = host_slots(self.plan)
        self.state = "paused"
        self.fault: dict | None = None
        self.flights: list[Flight] = []
        self.flight: Flight | None = None
        self.behind = False
        self.failsafe_active = False
        self.message = ""
        self._lock = threading.Lock()
        self._client: dict[str, tuple[float, ...]] = {}
        self._contact: float | None = None
        self._applied: tuple[float, ...] = ()
        self._commands: collections.deque = collections.deque()
        self._wake = threading.Event()
        self._stop = False
        self._thread: threading.Thread | None = None
        self._listeners: list[Callable[[str, dict], None]] = []
        self._rtf_window: collections.deque = collections.deque()
        self._rtf_second: tuple[float, int] | None = None
        self._behind_until = 0.0
        self._anchor = (0.0, 0)
        self._frame_wall = -math.inf
        self._frame_key: tuple | None = None
        self.latest_frame: dict | None = None
        self.error: BaseException | None = None
        self._record_layout = self._layout()
        self._quads = self._quad_signals()
        self._begin_flight()

    # -- building -----------------------------------------------------------------------------------

    def _build(self, overrides: dict) -> tuple[Any, Any]:
        from ...plan.compiler import compile
        from ..runner import simulation_for
        plan = compile(self.diagram, params=overrides, t_end=self.t_end, **self._options)
        return plan, simulation_for(plan, self.backend)

    @staticmethod
    def _check_speed(speed: Any) -> None:
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not SPEED_MIN <= speed <= SPEED_MAX:
            raise ValueError(f"speed must be a number from {SPEED_MIN:g} to {SPEED_MAX:g}, got {speed!r}")

    def _layout(self) -> list[tuple[str, int, int, tuple]]:
        rec = Recording(self.plan)
        return [(name, a, b, shape) for name, (a, b), shape in zip(rec.names, rec._slices, rec.shapes)]

    def _quad_signals(self) -> list[tuple[str, str, str, str]]:
        """(path, position, angles, omega) signal names of every QuadcopterDynamics block."""
        out = []
        for nd in self.plan.nodes:
            if nd.type == "QuadcopterDynamics":
                w = self.plan.signals[nd.ins[0]]
                out.append((nd.path, f"{nd.path}.position", f"{nd.path}.angles", f"{w.block}.{w.port}"))
        return out

    @property
    def end_step(self) -> int | None:
        return None if self.t_end is None else self.plan.n_steps

    @property
    def k(self) -> int:
        return self.sim.k

    @property
    def t(self) -> float:
        return self.sim.k * self.plan.dt

    # -- the thread ---------------------------------------------------------------------------------

    def start(self, paused: bool = False) -> "LiveRuntime":
        """Start the runtime's thread (running, or paused until `resume`)."""
        if self._thread is not None:
            raise RuntimeError("the runtime is already started")
        self.state = "paused" if paused else "running"
        self._reanchor()
        self._thread = threading.Thread(target=self._loop, name="blockrun-live", daemon=True)
        self._thread.start()
        self._status("started" + (" (paused)" if paused else ""))
        return self

    def stop(self, timeout: float = 30.0) -> None:
        """End the current flight (recording complete) and the thread."""
        self._stop = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                raise RuntimeError("the live runtime did not stop in time")
        elif self.flight is not None:
            self._end_flight("stop")

    def _loop(self) -> None:
        try:
            while not self._stop:
                self._run_commands()
                now = self._clock()
                self._check_failsafe(now)
                timeout = 1.0 / self.frame_hz
                if self.state == "running":
                    timeout = self._tick(now)
                self._maybe_frame()
                if self.state == "running":  # wake for the next frame, too
                    timeout = min(timeout, max(0.0005, self._frame_wall - self._clock()))
                self._wake.wait(timeout)
                self._wake.clear()
            self._run_commands()
        except BaseException as exc:  # a bug: say so, keep the recording, fail the waiting callers
            self.error = exc
            log.exception("live runtime stopped by an internal error")
        finally:
            for _, _, fut in self._commands:
                if not fut.done():
                    fut.set_exception(RuntimeError("the live runtime stopped"))
            if self.flight is not None:
                self._end_flight("stop")

    def _advance(self, k_to: int) -> None:
        try:
            advance(self.sim, self.rows, k_to)
        except SimulationFault as exc:
            self.state = "fault"
            self.fault = {"block": exc.block, "port": exc.port, "t": exc.t, "step": exc.step,
                          "message": exc.format()}
            if self.flight is not None:
                self.flight.status, self.flight.message = "failed", exc.format()
            log.error("fault: %s", exc.format())
            self._status(f"paused by a fault at t = {exc.t:.6g} s: {exc.block}.{exc.port}; reset or restart")

    # -- flights ------------------------------------------------------------------------------------

    def _begin_flight(self) -> None:
        number = len(self.flights) + 1
        trace = StickTrace(self.slots)
        self._applied = self._neutral()
        trace.add(0, self._applied)
        target = (self.recorder.begin(self, number) if self.recorder is not None else Recording(self.plan))
        self.flight = Flight(number, dict(self.overrides), target, trace, time.time(),
                             speeds=[{"step": 0, "t": 0.0, "speed": self.speed}])
        self._flight_wall0 = self._clock()
        self.flights.append(self.flight)
        self.rows = BoundaryRows(target)
        self._advance(0)  # the row at step 0, so that a frame has values before the first step

    def _end_flight(self, why: str) -> None:
        fl = self.flight
        if fl is None:
            return
        self.flight = None
        self.rows.flush()
        fl.ended_by = why if fl.status != "failed" else f"fault, then {why}"
        if fl.status == "flying":
            fl.status = "ok"
            fl.message = f"flown live; ended by {why}"
        fl.steps = self.k
        fl.trace.end = self.k
        fl.wall_s = self._clock() - self._flight_wall0
        if self.recorder is not None:
            self.recorder.end(self, fl)

    def wait_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Poll `predicate` (every millisecond) until true or `timeout` seconds; return it."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.001)
        return bool(predicate())
