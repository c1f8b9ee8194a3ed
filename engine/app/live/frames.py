"""The live runtime's messages (protocol v1): the status, and frames of the current step (every
record value, each QuadcopterDynamics block's pose and rotor speeds, the inputs in effect) on a
fixed grid of 1/frame_hz, to every listener.
"""
from __future__ import annotations

import logging
import math
from typing import Any, Callable

import numpy as np

log = logging.getLogger("blockrun.live")


class Frames:
    """The message part of `LiveRuntime` (engine/app/live/runtime.py), whose state it reports;
    it keeps ``_listeners``, ``latest_frame`` and the frame grid ``_frame_wall``, ``_frame_key``."""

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


def _num(v: Any) -> float | None:
    """A float for JSON: NaN and Inf become None (JSON has no such numbers)."""
    f = float(v)
    return f if math.isfinite(f) else None
