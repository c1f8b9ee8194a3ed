"""The live runtime's commands: pause, resume, step, reset, restart (with new params), speed.

A command is queued for the runtime's thread (`submit`), which runs it between steps; its
Future gets the result, or the error (ValueError for a command that does not apply now,
DiagramError for bad restart params, after which the flight goes on).
"""
from __future__ import annotations

import math
from concurrent.futures import Future
from typing import Any

from ...base.errors import DiagramError, Location
from .sticks import host_slots


class Commands:
    """The command part of `LiveRuntime` (engine/app/live/runtime.py), whose state and
    building it uses (``_build``, ``_begin_flight``, ``_end_flight``, ``_advance``, ...)."""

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
