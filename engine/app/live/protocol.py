"""The live WebSocket protocol, version 1: checking what a client sends (docs/live.md).

Nothing a client sends is executed: a message is JSON, checked against the schema below field by
field, and only then handed to the runtime as plain numbers and strings (restart params go
through the compiler's restricted expression evaluator, like ``--set``).
"""
from __future__ import annotations

import collections
import json
import math
import time
from typing import Any

PROTOCOL = 1
MAX_BYTES = 4096          # a larger message is refused (too_large)
MAX_RATE = 200            # messages per second per client; more are refused (rate_limited)
MAX_PARAMS = 64
ACTIONS = ("pause", "resume", "step", "reset")

#: type -> the fields a message of that type has (besides "type"); no others are allowed
FIELDS = {"input": ("name", "value"), "control": ("action",), "speed": ("value",),
          "restart": ("params",), "ping": ()}


class ProtocolError(ValueError):
    """A refused client message: `code` is the error frame's code."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


def _no_constants(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def parse(text: Any) -> dict:
    """A client message checked against the schema (ProtocolError otherwise)."""
    if isinstance(text, (bytes, bytearray)):
        raise ProtocolError("bad_message", "binary frames are not part of the protocol: send JSON text")
    if len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise ProtocolError("too_large", f"message of {len(text.encode('utf-8', 'surrogatepass'))} bytes; "
                                         f"at most {MAX_BYTES} are accepted")
    try:
        msg = json.loads(text, parse_constant=_no_constants)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError("bad_json", f"not JSON: {exc}") from None
    if not isinstance(msg, dict):
        raise ProtocolError("bad_message", "a message is a JSON object with a \"type\"")
    kind = msg.get("type")
    if kind not in FIELDS:
        raise ProtocolError("bad_message", f"unknown message type {kind!r}; types: {', '.join(FIELDS)}")
    extra = sorted(set(msg) - {"type", *FIELDS[kind]})
    missing = [f for f in FIELDS[kind] if f not in msg]
    if extra:
        raise ProtocolError("bad_message", f"{kind}: unknown field {extra[0]!r}")
    if missing:
        raise ProtocolError("bad_message", f"{kind}: missing field {missing[0]!r}")
    if kind == "input":
        if not isinstance(msg["name"], str):
            raise ProtocolError("bad_message", "input: 'name' must be a string")
        v = msg["value"]
        if not (_number(v) or (isinstance(v, list) and 0 < len(v) <= 64 and all(_number(x) for x in v))):
            raise ProtocolError("bad_message", "input: 'value' must be a finite number or a list of them")
    elif kind == "control":
        if msg["action"] not in ACTIONS:
            raise ProtocolError("bad_message", f"control: action must be one of {', '.join(ACTIONS)}")
    elif kind == "speed":
        if not _number(msg["value"]) or not 0.1 <= msg["value"] <= 10:
            raise ProtocolError("bad_message", "speed: 'value' must be a number from 0.1 to 10")
    elif kind == "restart":
        p = msg["params"]
        if not isinstance(p, dict) or not 0 < len(p) <= MAX_PARAMS:
            raise ProtocolError("bad_message", f"restart: 'params' must be a map of 1 to {MAX_PARAMS} params")
    return msg


class RateLimit:
    """At most `rate` messages in any second (a sliding window)."""

    def __init__(self, rate: int = MAX_RATE, clock: Any = time.monotonic) -> None:
        self.rate = rate
        self.clock = clock
        self.times: collections.deque = collections.deque()

    def allow(self) -> bool:
        now = self.clock()
        while self.times and now - self.times[0] >= 1.0:
            self.times.popleft()
        if len(self.times) >= self.rate:
            return False
        self.times.append(now)
        return True
