"""Resource limits: how much a diagram may ask of the machine.

A diagram is untrusted data, so every dimension that could make blockrun hang or
exhaust memory has a limit. Each limit has a name; an error that hits one says which
and how to raise it:

- on the command line: ``--limit NAME=VALUE`` (repeatable, any command that loads a diagram);
- in the environment: ``BLOCKRUN_LIMIT_<NAME>=VALUE`` (for example ``BLOCKRUN_LIMIT_BLOCKS=20000``);
- from Python: ``with limits.raised(blocks=20_000): ...`` or ``limits.configure(blocks=20_000)``
  (both set the limit for the whole process, not per thread).

The command line wins over the environment, the environment over the default.
`LIMITS` is the table the documentation (docs/limits.md) is checked against.
"""
from __future__ import annotations

import contextlib
import contextvars
import os
from dataclasses import dataclass
from typing import Iterator, Mapping


@dataclass(frozen=True)
class Limit:
    """One limit: its `name`, `default` value, `unit` and what it bounds."""

    name: str
    default: int
    unit: str
    bounds: str


LIMITS: dict[str, Limit] = {lim.name: lim for lim in (
    Limit("file_bytes", 5_000_000, "bytes", "size of one diagram, subsystem or sweep file"),
    Limit("nesting", 64, "levels", "nesting of YAML mappings and lists in one file"),
    Limit("yaml_values", 100_000, "values", "values in one file (lines and list items before parsing, then after expanding YAML aliases `*name`)"),
    Limit("blocks", 10_000, "blocks", "blocks in a diagram, every subsystem's blocks counted"),
    Limit("include_depth", 16, "files", "subsystem files nested inside one another"),
    Limit("signal_size", 100_000, "elements", "elements of one signal (a vector port)"),
    Limit("ports", 1_000, "ports", "ports a parameter may create (Mux n, Sum signs, ...)"),
    Limit("steps", 2_000_000_000, "steps", "steps of one run (t_end / dt)"),
    Limit("expr_length", 2_000, "characters", "length of one expression"),
    Limit("expr_nodes", 500, "operations", "operations in one expression"),
    Limit("expr_parens", 40, "levels", "parentheses nested in one expression"),
    Limit("expr_cost", 100_000_000, "element operations",
          "work to evaluate a diagram's params: per expression, its operations times the elements "
          "of its largest (broadcast) operand, summed over the diagram"),
    Limit("instances", 10_000, "instances", "instances of one batch: --sweep combinations, --sweep-file rows, --batch"),
    Limit("plot_panels", 100, "panels", "panels of all the figures in 'plots:' (an xy or xyz figure counts one)"),
    Limit("text_length", 200, "characters", "length of one plot title or panel label"),
    Limit("param_elements", 1_000_000, "elements", "elements of one expression's value (a matrix built by broadcasting)"),
    Limit("output_bytes", 2_000_000_000, "bytes",
          "estimated size of the files a run records (rows x columns x instances x bytes per value); "
          "`--force` runs past it"),
)}

ENV_PREFIX = "BLOCKRUN_LIMIT_"
_configured: dict[str, int] = {}


class LimitError(ValueError):
    """A malformed limit setting (an unknown name or a value that is not a positive integer)."""


class LimitExceeded(ValueError):
    """Input beyond limit `name`; `hint` says how to raise it (a ValueError, so parameter
    validators may raise it and the located error keeps the hint)."""

    def __init__(self, message: str, name: str) -> None:
        super().__init__(message)
        self.name = name
        self.hint = how_to_raise(name)


def _parse_value(name: str, value: object) -> int:
    if name not in LIMITS:
        import difflib
        near = difflib.get_close_matches(name, LIMITS, n=1)
        raise LimitError(f"unknown limit '{name}'" + (f" (did you mean '{near[0]}'?)" if near else "")
                         + f"; the limits are {', '.join(LIMITS)}")
    try:
        number = float(str(value).replace("_", "")) if not isinstance(value, (int, float)) else value
    except ValueError:
        raise LimitError(f"limit '{name}': expected a positive integer, got {value!r}") from None
    if isinstance(number, bool) or not float(number).is_integer() or number < 1:
        raise LimitError(f"limit '{name}': expected a positive integer, got {value!r}")
    return int(number)


def get(name: str) -> int:
    """The current value of limit `name` (configured, else from the environment, else the default).
    Inside `metering` (one elaboration) each limit is read once, when first asked for."""
    meter_ = _meter.get()
    if meter_ is None:
        return _read(name)
    value = meter_.limits.get(name)
    if value is None:
        value = meter_.limits[name] = _read(name)
    return value


def _read(name: str) -> int:
    if name in _configured:
        return _configured[name]
    env = os.environ.get(ENV_PREFIX + name.upper())
    if env is not None:
        try:
            return _parse_value(name, env)
        except LimitError:
            pass  # a broken environment variable must not hide the diagram's own error; it is reported by check_environment
    return LIMITS[name].default


def check_environment() -> None:
    """Raise `LimitError` for a malformed ``BLOCKRUN_LIMIT_*`` variable (the CLI calls this up front)."""
    for key, value in os.environ.items():
        if key.startswith(ENV_PREFIX):
            name = key[len(ENV_PREFIX):].lower()
            try:
                _parse_value(name, value)
            except LimitError as exc:
                raise LimitError(f"environment variable {key}: {exc}") from None


def configure(**values: object) -> None:
    """Set limits for this process, e.g. ``configure(blocks=20_000)``."""
    parsed = {name: _parse_value(name, v) for name, v in values.items()}
    _configured.update(parsed)


@contextlib.contextmanager
def raised(**values: object) -> Iterator[None]:
    """Set limits for the duration of a ``with`` block, then restore the previous settings."""
    saved = dict(_configured)
    try:
        configure(**values)
        yield
    finally:
        _configured.clear()
        _configured.update(saved)


def parse_assignments(items: list[str]) -> dict[str, int]:
    """``["blocks=20000", "file_bytes=1e7"]`` -> ``{"blocks": 20000, "file_bytes": 10000000}``."""
    out: dict[str, int] = {}
    for item in items:
        name, eq, value = item.partition("=")
        if not eq or not name.strip() or not value.strip():
            raise LimitError(f"--limit {item!r}: expected NAME=VALUE, e.g. --limit blocks=20000")
        out[name.strip()] = _parse_value(name.strip(), value.strip())
    return out


def how_to_raise(name: str) -> str:
    """The hint an error ends with: which limit was hit and how to raise it."""
    return (f"limit '{name}' is {get(name):,} {LIMITS[name].unit}; raise it with --limit {name}=N "
            f"(or {ENV_PREFIX}{name.upper()}=N)")


def current() -> Mapping[str, int]:
    """Every limit's current value (recorded in run.json)."""
    return {name: get(name) for name in LIMITS}


class CostMeter:
    """Counts the element operations spent evaluating params (limit ``expr_cost``)."""

    def __init__(self) -> None:
        self.spent = 0
        self.limits: dict[str, int] = {}  # the limits as read during this meter's elaboration

    def charge(self, cost: int) -> None:
        """Add `cost`; raise `LimitExceeded` (the caller locates it) past the limit."""
        self.spent += cost
        limit = get("expr_cost")
        if self.spent > limit:
            raise LimitExceeded(f"evaluating the params takes more than {limit:,} element operations "
                                f"(this expression alone: {cost:,})", "expr_cost")


_meter: contextvars.ContextVar[CostMeter | None] = contextvars.ContextVar("blockrun_expr_cost_meter", default=None)


@contextlib.contextmanager
def metering() -> Iterator[CostMeter]:
    """Share one `CostMeter` among every param evaluated inside the ``with`` (one diagram's
    elaboration; a nested ``with`` shares the outer meter). Per thread and task (a ContextVar)."""
    outer = _meter.get()
    meter_ = outer if outer is not None else CostMeter()
    token = _meter.set(meter_)
    try:
        yield meter_
    finally:
        _meter.reset(token)


def meter() -> CostMeter:
    """The active meter (a fresh one per call outside `metering`: each expression is then checked alone)."""
    return _meter.get() or CostMeter()


def check_instances(n: int, loc: "object", what: str) -> None:
    """Refuse a batch of more than the 'instances' limit, before it is built (`loc`: a Location)."""
    from .errors import DiagramError
    if n > get("instances"):
        raise DiagramError(f"{what}: {n:,} instances, more than {get('instances'):,}", loc,
                           hint="split the batch across runs, or " + how_to_raise("instances"))
