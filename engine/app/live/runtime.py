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
import itertools
import logging
import math
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ...base.errors import DiagramError, Location, SimulationFault
from ...output.recording import Recording
from .sticks import HostSlot, StickTrace, apply_values, host_slots, live_overrides

log = logging.getLogger("blockrun.live")

SPEED_MIN, SPEED_MAX = 0.1, 10.0
STATES = ("running", "paused", "fault", "ended")


class BoundaryRows:
    """A `Recording` adapter for stepping in pieces: each `run(t_end)` of a backend records the
    rows of its steps and the row at its end; the next piece starts by recording that same step
    again, with the host inputs it really takes, and that row replaces the held one. So the
    recording has exactly one row per step, the one a single uninterrupted run would have."""

    def __init__(self, target: Recording) -> None:
        self.target = target
        self.n, self.width = target.n, target.width
        self._held: tuple[float, np.ndarray] | None = None   # (t, (N, C)) not yet passed on

    def append(self, t: float, row: list) -> None:
        n = self.n
        flat = (np.concatenate([np.asarray(v, dtype=float).reshape(n, -1) for v in row], axis=1)
                if row else np.zeros((n, 0)))
        self.extend([t], flat[None])

    def extend(self, times: Any, table: Any) -> None:
        times = np.asarray(times, dtype=float)
        if not len(times):
            return
        table = np.asarray(table, dtype=float).reshape(len(times), self.n, self.width)
        if self._held is not None and self._held[0] != times[0]:
            self.target.extend([self._held[0]], self._held[1][None])
        self._held = None
        if len(times) > 1:
            self.target.extend(times[:-1], table[:-1])
        self._held = (float(times[-1]), table[-1].copy())

    @property
    def last(self) -> tuple[float, np.ndarray] | None:
        """(t, values of instance 0) of the latest row (held or passed on)."""
        if self._held is not None:
            return self._held[0], self._held[1][0]
        row = self.target.last_row
        return None if row is None else (float(row[0]), row[1:])

    def flush(self) -> None:
        """Pass the held row on (at the end of a flight)."""
        if self._held is not None:
            self.target.extend([self._held[0]], self._held[1][None])
            self._held = None

    def __len__(self) -> int:
        return len(self.target) + (self._held is not None)


def advance(sim: Any, rows: BoundaryRows, k_to: int, progress: Callable[[int, int], None] | None = None,
            stop: Callable[[], bool] | None = None) -> None:
    """Step `sim` to step index `k_to` with its own `run`, recording through `rows`."""
    sim.run((k_to + 0.5) * sim.plan.dt, recording=rows, progress=progress, stop=stop)


def replay(sim: Any, trace: StickTrace, end: int, recording: Recording,
           progress: Callable[[int, int], None] | None = None, stop: Callable[[], bool] | None = None) -> None:
    """Step `sim` from step 0 to `end`, applying each row of `trace` before the step of its
    index, recording every step into `recording` (a `SimulationFault` propagates; what was
    recorded before it stays). The same pieces of the same API the live runtime uses.
    `progress(k, end)` as for a run; `stop()` true ends the replay early."""
    rows = BoundaryRows(recording)
    bar = None if progress is None else (lambda k, _: progress(k, end))
    try:
        advance(sim, rows, 0)
        marks = [k for k, _ in trace.rows] + [end]
        for (k, values), nxt in zip(trace.rows, marks[1:]):
            if k > end or (stop is not None and stop()):
                break
            apply_values(sim, trace.slots, values)
            advance(sim, rows, min(nxt, end), bar, stop)
    finally:
        rows.flush()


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


class LiveRuntime:
    """A diagram flown live (see the module docstring). Thread-safe: every method may be called
    from any thread; the stepping happens in the runtime's own thread."""

    #: Shortest sleep between ticks [s]: steps come in batches of about this much schedule (each
    #: piece costs about one step more, for its end row), and inputs wait at most this long.
    TICK_S = 0.008
    #: Most schedule one tick takes at once [s] (keeps inputs and commands responsive).
    MAX_BATCH_S = 0.02
    #: Lag behind schedule beyond which the schedule slips instead of catching up [s].
    LAG_S = 0.1
    #: How long after the last slip 'behind' stays set [s].
    BEHIND_HOLD_S = 1.0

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

    def _tick(self, now: float) -> float:
        """Take the steps due by `now`; return how long to sleep."""
        dt, speed = self.plan.dt, self.speed
        wall0, k0 = self._anchor
        due = k0 + int((now - wall0) * speed / dt + 1e-9)
        end = self.end_step
        if end is not None:
            due = min(due, end)
        n = min(due - self.k, max(1, math.ceil(self.MAX_BATCH_S * speed / dt)))
        if n > 0:
            self._apply_inputs()
            self._advance(self.k + n)
        after = self._clock()
        self._pace(after)
        if end is not None and self.k >= end and self.state == "running":
            self.state = "ended"
            self._status(f"the flight reached t_end = {self.t_end:g} s: reset for another")
        wall0, k0 = self._anchor
        next_due = wall0 + (self.k + 1 - k0) * dt / speed
        return max(self.TICK_S, min(next_due - after, 1.0 / self.frame_hz))

    def _pace(self, now: float) -> None:
        """Slip the schedule when too far behind; measure the real-time factor."""
        dt, speed = self.plan.dt, self.speed
        wall0, k0 = self._anchor
        lag = (now - wall0) - (self.k - k0) * dt / speed
        if lag > self.LAG_S and self.state == "running":
            if self.flight is not None:
                self.flight.slipped_s += lag * speed
            self._anchor = (now, self.k)
            self._behind_until = now + self.BEHIND_HOLD_S
            if not self.behind:
                self.behind = True
                if self.flight is not None:
                    self.flight.behind_episodes += 1
                log.warning("behind: %s cannot keep up with speed %g at t = %.3f s (real-time factor %.2f); "
                            "simulated time slips behind wall time", self.plan.name, speed, self.t,
                            self.rtf or 0.0)
                self._status(f"behind: cannot keep up with speed {speed:g}; simulated time slips")
        elif self.behind and now > self._behind_until:
            self.behind = False
            log.info("caught up: back on schedule at t = %.3f s", self.t)
            self._status("back on schedule")
        win = self._rtf_window
        win.append((now, self.k))
        while len(win) > 2 and now - win[0][0] > 1.0:
            win.popleft()
        if self._rtf_second is None:
            self._rtf_second = (now, self.k)
        elif now - self._rtf_second[0] >= 1.0 and self.flight is not None:
            w, k = self._rtf_second
            self.flight.rtf.append(round((self.k - k) * dt / (now - w), 6))
            self._rtf_second = (now, self.k)

    @property
    def rtf(self) -> float | None:
        """Simulated seconds per wall second over the last second of running (0 when paused)."""
        if self.state != "running":
            return 0.0
        win = list(self._rtf_window)
        if len(win) < 2 or win[-1][0] - win[0][0] < 0.05:
            return None
        return (win[-1][1] - win[0][1]) * self.plan.dt / (win[-1][0] - win[0][0])

    def _reanchor(self) -> None:
        now = self._clock()
        self._anchor = (now, self.k)
        self._rtf_window.clear()
        self._rtf_second = None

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

    # -- host inputs --------------------------------------------------------------------------------

    def set_input(self, name: str, value: Any) -> None:
        """The client's latest value for host input `name` (taken at the next step boundary).
        Raises ValueError for an unknown name, a wrong shape or a non-finite value."""
        slot = next((s for s in self.slots if s.name == name), None)
        if slot is None:
            raise ValueError(f"no host input named {name!r}; inputs: {', '.join(s.name for s in self.slots) or 'none'}")
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"input {name!r} takes numbers, got {value!r}") from None
        if arr.shape != slot.shape:
            what = "a number" if not slot.shape else f"{slot.size} numbers"
            raise ValueError(f"input {name!r} takes {what} ({', '.join(slot.axes) if slot.shape else 'shape ()'}), "
                             f"got shape {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"input {name!r}: values must be finite, got {value!r}")
        with self._lock:
            self._client[name] = tuple(arr.reshape(-1).tolist())
        self.ping()

    def ping(self) -> None:
        """A sign of life from the controlling client (keeps the failsafe from firing)."""
        with self._lock:
            self._contact = self._clock()
            restored = self.failsafe_active
            self.failsafe_active = False
        if restored:
            self._status("contact restored")

    def release(self, reason: str = "the controlling client disconnected") -> None:
        """Every host input back to neutral now (and the failsafe disarmed until the next contact)."""
        with self._lock:
            self._client.clear()
            self._contact = None
        self._status(f"{reason}: inputs neutral")
        self._wake.set()

    def _check_failsafe(self, now: float) -> None:
        if self.failsafe_s is None:
            return
        with self._lock:
            fire = self._contact is not None and not self.failsafe_active and now - self._contact > self.failsafe_s
            if fire:
                self._client.clear()
                self.failsafe_active = True
        if fire:
            log.warning("failsafe: no message from the controlling client for %g s; inputs neutral", self.failsafe_s)
            self._status(f"failsafe: no message for {self.failsafe_s:g} s; inputs neutral")

    def _neutral(self) -> tuple[float, ...]:
        return tuple(itertools.chain.from_iterable(s.neutral for s in self.slots))

    def _wanted(self) -> tuple[float, ...]:
        with self._lock:
            client = dict(self._client)
        return tuple(itertools.chain.from_iterable(client.get(s.name, s.neutral) for s in self.slots))

    def _apply_inputs(self) -> None:
        """At a step boundary: the client's values become the inputs in effect (a trace row)."""
        values = self._wanted()
        if values != self._applied:
            apply_values(self.sim, self.slots, values)
            self._applied = values
            self.flight.trace.add(self.k, values)

    def inputs(self) -> dict[str, Any]:
        """The host inputs in effect, by name (a list for a vector input)."""
        out, pos = {}, 0
        for s in self.slots:
            chunk = list(self._applied[pos:pos + s.size])
            pos += s.size
            out[s.name] = chunk if s.shape else chunk[0]
        return out

    # -- commands -----------------------------------------------------------------------------------

    def submit(self, action: str, *args: Any) -> Future:
        """Queue a command for the runtime's thread; the Future gets its result (or its error:
        ValueError for a command that does not apply now, DiagramError for bad restart params)."""
        fut: Future = Future()
        if action not in ("pause", "resume", "step", "reset", "restart", "speed"):
            fut.set_exception(ValueError(f"unknown action {action!r}"))
            return fut
        if self._thread is None or not self._thread.is_alive():
            try:
                fut.set_result(getattr(self, f"_do_{action}")(*args))
            except Exception as exc:
                fut.set_exception(exc)
            return fut
        self._commands.append((action, args, fut))
        self._wake.set()
        return fut

    def _call(self, action: str, *args: Any, timeout: float = 60.0) -> Any:
        return self.submit(action, *args).result(timeout)

    def pause(self) -> None:
        self._call("pause")

    def resume(self) -> None:
        self._call("resume")

    def step(self) -> None:
        """One step (pausing first when running)."""
        self._call("step")

    def reset(self) -> None:
        """A new flight from the initial state (same params)."""
        self._call("reset")

    def restart(self, params: dict) -> None:
        """A new flight with top-level `params` changed (expressions, as ``--set``; cumulative
        over restarts). Raises DiagramError with the compiler's words; the flight goes on then."""
        self._call("restart", params)

    def set_speed(self, speed: float) -> None:
        self._call("speed", speed)

    def _run_commands(self) -> None:
        while self._commands:
            action, args, fut = self._commands.popleft()
            try:
                fut.set_result(getattr(self, f"_do_{action}")(*args))
            except Exception as exc:  # reported to the caller; the flight goes on
                fut.set_exception(exc)

    def _do_pause(self) -> None:
        if self.state == "running":
            self.state = "paused"
            self._status("paused")

    def _do_resume(self) -> None:
        self._not_stopped("resume")
        if self.state == "paused":
            self.state = "running"
            self._reanchor()
            self._status("running")

    def _do_step(self) -> None:
        self._not_stopped("step")
        if self.state == "running":
            self.state = "paused"
        self._apply_inputs()
        self._advance(self.k + 1)
        self._status(f"stepped to t = {self.t:.6g} s")
        self._maybe_frame(force=True)

    def _not_stopped(self, what: str) -> None:
        if self.state == "fault":
            raise ValueError(f"cannot {what}: the flight is stopped by a fault; reset or restart")
        if self.state == "ended":
            raise ValueError(f"cannot {what}: the flight reached t_end; reset or restart")

    def _do_reset(self) -> None:
        self._end_flight("reset")
        self.sim.reset()
        self._after_new_flight("reset: a new flight from the initial state")

    def _do_restart(self, params: dict) -> None:
        params = self.check_params(params)
        overrides = dict(self.overrides, **params)
        plan, sim = self._build(overrides)        # a DiagramError leaves the flight as it is
        self._end_flight("restart")
        self.overrides, self.plan, self.sim = overrides, plan, sim
        self.slots = host_slots(plan)
        self._record_layout, self._quads = self._layout(), self._quad_signals()
        # before the new flight's status and frame: a client rebuilds what it drew from the old
        # plan (its params form, inputs, charts) first
        self._emit("plan", {"type": "plan", "flight": len(self.flights) + 1})
        self._after_new_flight("restart with " + ", ".join(f"{k}={v}" for k, v in params.items()))

    def check_params(self, params: Any) -> dict:
        """`params` for a restart: top-level params only, values as for ``--set`` (an expression
        string, a number, or a list of them). Names and values are then checked by the compiler,
        with the same words as ``--set``."""
        where = Location("<restart>")
        if not isinstance(params, dict) or not params:
            raise DiagramError("restart needs params: a map of top-level param names to values", where)
        out = {}
        for name, value in params.items():
            if not isinstance(name, str) or not name or "." in name:
                raise DiagramError(f"restart takes top-level params, not {name!r}", where,
                                   hint="block parameters ('block.param') are set with --set on the command line")
            if not _plain_value(value):
                raise DiagramError(f"param {name!r}: expected a number, an expression string or a list of them",
                                   where, hint="for example \"8\", \"deg(20)\" or [1, 2, 3]")
            out[name] = repr(value) if isinstance(value, (int, float)) else value
        return out

    def _do_speed(self, speed: float) -> None:
        self._check_speed(speed)
        self.speed = float(speed)
        self._reanchor()
        if self.flight is not None:
            self.flight.speeds.append({"step": self.k, "t": self.t, "speed": self.speed})
        self._status(f"speed {self.speed:g}")

    def _after_new_flight(self, message: str) -> None:
        self.fault = None
        if self.state in ("fault", "ended"):
            self.state = "paused"
        self.behind = False
        self._begin_flight()
        self._reanchor()
        self._status(message)
        self._maybe_frame(force=True)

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

    # -- frames and status ----------------------------------------------------------------------

    def add_listener(self, fn: Callable[[str, dict], None]) -> None:
        """`fn(kind, message)` for every 'frame' and 'status' message, and a 'plan' message
        when a restart has compiled a new plan (`plan`, `slots` and params are the new ones
        then). Called in the runtime's thread: return quickly."""
        self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[str, dict], None]) -> None:
        if fn in self._listeners:
            self._listeners.remove(fn)

    def _emit(self, kind: str, msg: dict) -> None:
        for fn in list(self._listeners):
            try:
                fn(kind, msg)
            except Exception:  # a listener's bug must not stop the flight
                log.exception("live listener failed")

    def status(self) -> dict:
        """The status message (protocol v1)."""
        return {"type": "status", "state": self.state, "speed": self.speed,
                "flight": self.flight.number if self.flight else len(self.flights),
                "fault": self.fault, "behind": self.behind, "failsafe": self.failsafe_active,
                "message": self.message}

    def _status(self, message: str) -> None:
        self.message = message
        self._emit("status", self.status())

    def frame(self) -> dict:
        """The frame message at the current step (protocol v1): every record value, each
        QuadcopterDynamics block's position, angles and rotor speeds, the inputs in effect."""
        last = self.rows.last if self.flight is not None else None
        values: dict[str, Any] = {}
        if last is not None:
            flat = last[1]
            for name, a, b, shape in self._record_layout:
                values[name] = _num(flat[a]) if shape == () else [_num(v) for v in flat[a:b]]
        quads = {}
        for path, pos, ang, om in self._quads:
            quads[path] = {"position": self._signal(pos), "angles": self._signal(ang), "omega": self._signal(om)}
        rtf = self.rtf
        return {"type": "frame", "t": self.t, "k": self.k, "state": self.state,
                "rtf": None if rtf is None else round(rtf, 4), "behind": self.behind,
                "values": values, "quads": quads, "inputs": self.inputs()}

    def _signal(self, name: str) -> list:
        try:
            return [_num(v) for v in np.asarray(self.sim.signal(name), dtype=float).reshape(-1)]
        except (ArithmeticError, ValueError):  # after a fault a value may not be computable
            return []

    def _maybe_frame(self, force: bool = False) -> None:
        now = self._clock()
        key = (self.k, self.state, self._applied, self.behind)
        if not force and (now < self._frame_wall or key == self._frame_key):
            return
        # frames on a fixed grid of 1/frame_hz (a late one does not push the next ones back)
        period = 1.0 / self.frame_hz
        self._frame_wall = max(self._frame_wall + period, now - period / 2)
        self._frame_key = key
        self.latest_frame = self.frame()
        self._emit("frame", self.latest_frame)

    def wait_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Poll `predicate` (every millisecond) until true or `timeout` seconds; return it."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.001)
        return bool(predicate())


def _num(v: Any) -> float | None:
    """A float for JSON: NaN and Inf become None (JSON has no such numbers)."""
    f = float(v)
    return f if math.isfinite(f) else None


def _plain_value(v: Any) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, (int, float)):
        return math.isfinite(v)
    if isinstance(v, str):
        return 0 < len(v) <= 200
    if isinstance(v, list):
        return 0 < len(v) <= 64 and all(_plain_value(x) and not isinstance(x, list) for x in v)
    return False
