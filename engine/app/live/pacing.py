"""The live runtime's pacing: which steps are due at wall-clock time x speed, slipping the
schedule (never bursting) when the diagram cannot keep up, and the real-time factor.

Step k is due at wall time ``anchor + (k - k_anchor) * dt / speed``. Each tick takes every
step that is due (at most `MAX_BATCH_S` of schedule at a time), then sleeps until the next one
is due (at least `TICK_S`). A lag beyond `LAG_S` re-anchors the schedule at the present and sets
``behind`` until `BEHIND_HOLD_S` pass without another slip.
"""
from __future__ import annotations

import logging
import math

log = logging.getLogger("blockrun.live")


class Pacing:
    """The pacing part of `LiveRuntime` (engine/app/live/runtime.py), whose state it uses:
    ``plan``, ``speed``, ``state``, ``flight``, ``k``, ``t``, ``behind`` and the schedule's
    ``_anchor``, ``_behind_until``, ``_rtf_window``, ``_rtf_second``."""

    #: Shortest sleep between ticks [s]: steps come in batches of about this much schedule (each
    #: piece costs about one step more, for its end row), and inputs wait at most this long.
    TICK_S = 0.008
    #: Most schedule one tick takes at once [s] (keeps inputs and commands responsive).
    MAX_BATCH_S = 0.02
    #: Lag behind schedule beyond which the schedule slips instead of catching up [s].
    LAG_S = 0.1
    #: How long after the last slip 'behind' stays set [s].
    BEHIND_HOLD_S = 1.0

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
