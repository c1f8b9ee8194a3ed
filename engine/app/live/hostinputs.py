"""The live runtime's host inputs: the client's latest values, taken only at step boundaries
(each change a row of the flight's stick trace), and the failsafe that returns them to neutral
when the controlling client goes quiet or away.
"""
from __future__ import annotations

import itertools
import logging
from typing import Any

import numpy as np

from .sticks import apply_values

log = logging.getLogger("blockrun.live")


class HostInputs:
    """The host-input part of `LiveRuntime` (engine/app/live/runtime.py), whose state it uses:
    ``slots``, ``sim``, ``flight``, ``failsafe_s``, ``failsafe_active`` and ``_lock``, ``_client``
    (name -> the client's latest values), ``_contact`` (the time of its last message),
    ``_applied`` (the values in effect)."""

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
