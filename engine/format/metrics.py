"""Metrics: one number per run, from its recorded signals (the diagram's ``metrics:`` section).

    metrics:
      overshoot: max(z) - 1
      rms_z: rms(z - z_d)
      final_psi: final(psi)

A metric is an expression in the parameter language (engine/base/expr.py) in which every recorded
signal appears inside a *reducer* that turns its time series into one number:

    max(x) min(x)          largest / smallest value over the run (NaN if any value is NaN)
    mean(x) rms(x) std(x)  mean, root mean square, population standard deviation
    initial(x) final(x)    the first / last recorded value
    integral(x)            the trapezoidal integral over the recorded time [unit of x * s]

The reducer's argument is evaluated elementwise at each recorded sample: signals (scalar
``record`` columns), ``t`` (the time in s), numbers and the usual functions; ``max`` and
``min`` with two or more arguments stay elementwise (``max(a, b)``). Metrics are computed while
the run records, chunk by chunk (no trace is kept for them), over the recorded samples: with
``--record-every K`` they see every K-th step. A batch computes them for all instances at once.
"""
from __future__ import annotations

import ast
import difflib
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base import expr, limits, names
from ..base.errors import DiagramError, Location

REDUCERS = ("max", "min", "mean", "rms", "std", "initial", "final", "integral")
TIME_NAME = "t"
_SLOT = "reduced{}__"  # the name standing for a reducer's result in the outer expression


@dataclass(frozen=True)
class Metric:
    """A checked metric: `outer` combines the reducers' results, named `_SLOT.format(i)`."""

    name: str
    source: str
    loc: Location
    outer: expr.Expr
    reducers: tuple[tuple[str, expr.Expr], ...]

    @property
    def names(self) -> set[str]:
        """The signals and params it reads (not ``t``)."""
        return ({n for _, inner in self.reducers for n in inner.names} | set(self.outer.names)) - {TIME_NAME} \
            - {_SLOT.format(i) for i in range(len(self.reducers))}


def _is_reducer(node: ast.AST) -> bool:
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in REDUCERS
            and (node.func.id not in ("max", "min") or len(node.args) == 1))


def parse_metric(name: str, source: Any, loc: Location, columns: list[str], params: list[str] = ()) -> Metric:
    """Check one metric against the diagram's record columns and top-level params; raise a located
    DiagramError."""
    where = f"metric '{name}'"
    if isinstance(source, bool) or not isinstance(source, (str, int, float)):
        raise DiagramError(f"{where} must be an expression such as max(z) - 1", loc)
    text = str(source).strip()
    if len(text) > limits.get("expr_length"):
        _checked(text, where, loc)  # refused by the expression limits, with their message
    try:
        tree = ast.parse(text, mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        _checked(text, where, loc)  # the parser's located words (and the units hints)
        raise DiagramError(f"{where}: invalid expression", loc) from None
    reducers: list[tuple[str, expr.Expr]] = []

    class Replace(ast.NodeTransformer):
        def visit_Call(self, node: ast.Call) -> ast.AST:
            if not _is_reducer(node):
                return self.generic_visit(node)
            kind = node.func.id
            if len(node.args) != 1 or node.keywords:
                raise DiagramError(f"{where}: {kind}() takes one argument", loc)
            if any(_is_reducer(n) for n in ast.walk(node.args[0])):
                raise DiagramError(f"{where}: reducers cannot be nested ({kind} of a {kind}-like result)", loc,
                                   hint="a reducer's argument is evaluated at each sample, e.g. max(z - z_d)")
            reducers.append((kind, _checked(ast.unparse(node.args[0]), where, loc)))
            return ast.copy_location(ast.Name(id=_SLOT.format(len(reducers) - 1), ctx=ast.Load()), node)

    outer = _checked(ast.unparse(Replace().visit(tree)), where, loc)
    slots = {_SLOT.format(i) for i in range(len(reducers))}
    loose = sorted(outer.names - slots - set(params))
    if loose:
        raise DiagramError(f"{where} uses '{loose[0]}' outside a reducer: a metric is one number per run", loc,
                           hint=f"wrap it in one of {', '.join(REDUCERS)}: for example final({loose[0]})")
    if not reducers:
        raise DiagramError(f"{where} reads no signal", loc, hint="for example max(z) or rms(z - z_d)")
    for _, inner in reducers:
        for used in sorted(inner.names - {TIME_NAME} - set(params)):
            if used not in columns:
                near = difflib.get_close_matches(used, list(columns) + list(params), n=1)
                raise DiagramError(f"{where}: '{used}' is not a 'record' column", loc,
                                   hint=f"did you mean '{near[0]}'?" if near else
                                   "metrics read recorded signals and top-level params: add it to 'record'")
    return Metric(name, text, loc, outer, tuple(reducers))


def _checked(text: str, where: str, loc: Location) -> expr.Expr:
    try:
        return expr.parse(text)
    except expr.ExprError as exc:
        raise DiagramError(f"{where}: {exc.message}", loc, hint=exc.hint) from None


def parse_metrics(raw: Any, loc: Location, columns: list[str], params: list[str] = ()) -> dict[str, Metric]:
    """The ``metrics:`` section: a mapping of metric names to expressions."""
    from .yamlio import LocDict
    if not isinstance(raw, LocDict):
        raise DiagramError("'metrics' must be a mapping of names to expressions", loc,
                           hint="for example  metrics: {overshoot: max(z) - 1, rms_z: rms(z - z_d)}")
    out: dict[str, Metric] = {}
    for name, source in raw.items():
        names.check(names.COLUMN, name, raw.key_loc(name), "metric name", "it names a summary.csv column",
                    fallback="metric")
        out[name] = parse_metric(name, source, raw.loc_of(name), columns, params)
    return out


def _running_sum(acc: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """acc + rows[0] + rows[1] + ..., added strictly left to right (cumsum is sequential), so the
    result does not depend on how the run's rows were split into chunks or on the batch size."""
    return np.cumsum(np.concatenate([acc[None], rows]), axis=0)[-1]


class _Reduction:
    """One reducer's running state over (T, N) chunks of its argument. Sums are sequential and
    the state carries over chunks, so a metric is bit-identical however the rows arrive (a
    single run streaming 1000 rows at a time, a batch kept whole, a replay)."""

    def __init__(self, kind: str, n: int) -> None:
        self.kind, self.count = kind, 0
        self.acc = np.full(n, np.nan)
        self.sum = np.zeros(n)
        self.sumsq = np.zeros(n)
        self.shift = np.zeros(n)  # std: sums of (x - shift), shift = the first value (stable variance)
        self.last_t: float | None = None
        self.last_v: np.ndarray | None = None

    def add(self, times: np.ndarray, v: np.ndarray) -> None:
        k, first = self.kind, self.count == 0
        if k == "max":
            self.acc = v.max(axis=0) if first else np.maximum(self.acc, v.max(axis=0))
        elif k == "min":
            self.acc = v.min(axis=0) if first else np.minimum(self.acc, v.min(axis=0))
        elif k in ("mean", "rms"):
            self.sum = _running_sum(self.sum, v if k == "mean" else v * v)
        elif k == "std":
            if first:
                self.shift = v[0].copy()
            d = v - self.shift
            self.sum, self.sumsq = _running_sum(self.sum, d), _running_sum(self.sumsq, d * d)
        elif k == "initial":
            if first:
                self.acc = v[0].copy()
        elif k == "final":
            self.acc = v[-1].copy()
        elif k == "integral":
            prev_t = times[:-1] if self.last_v is None else np.concatenate([[self.last_t], times[:-1]])
            prev_v = v[:-1] if self.last_v is None else np.concatenate([self.last_v[None], v[:-1]])
            now_t, now_v = (times[1:], v[1:]) if self.last_v is None else (times, v)
            steps = (now_t - prev_t)[:, None] * (0.5 * (now_v + prev_v))  # the trapezoids, one per interval
            self.sum = _running_sum(self.sum, steps)
        self.count += len(v)
        self.last_t, self.last_v = float(times[-1]), v[-1].copy()

    def value(self) -> np.ndarray:
        if self.count == 0:
            return self.acc  # NaN: the run recorded nothing
        if self.kind == "mean":
            return self.sum / self.count
        if self.kind == "rms":
            return np.sqrt(self.sum / self.count)
        if self.kind == "std":
            return np.sqrt(np.maximum(self.sumsq / self.count - (self.sum / self.count) ** 2, 0.0))
        if self.kind == "integral":
            return self.sum
        return self.acc


class MetricsAccumulator:
    """Computes a diagram's metrics from a Recording's chunks (T, N, C) as they are recorded."""

    def __init__(self, metrics: dict[str, Metric], plan: Any) -> None:
        self.metrics = metrics
        self.n = plan.n
        self.columns: dict[str, tuple[int, int]] = {}
        pos = 0
        for name, sid in plan.record:
            shape = plan.signals[sid].shape
            size = int(np.prod(shape)) if shape else 1
            self.columns[name] = (pos, pos + size) if not shape else (-1, -1)
            pos += size
        self.params: dict[str, np.ndarray] = {}
        for m in metrics.values():
            for used in sorted(m.names):
                if used in self.columns:
                    if self.columns[used][0] < 0:
                        raise DiagramError(f"metric '{m.name}': '{used}' is a vector column; a metric reads "
                                           "scalar signals", m.loc, hint="record the element you want under its "
                                           f"own name (a Demux of {used}'s signal) and use that")
                    continue
                values = [np.asarray(plan.params[i][used], dtype=float) for i in range(self.n)]
                if any(v.ndim for v in values):
                    raise DiagramError(f"metric '{m.name}': the param '{used}' is not a number", m.loc,
                                       hint="metrics use scalar params")
                self.params[used] = np.array(values)
        self.reductions = {name: [_Reduction(kind, self.n) for kind, _ in m.reducers] for name, m in metrics.items()}

    def add(self, times: np.ndarray, chunk: np.ndarray) -> None:
        """One chunk: times (T,) and the recorded table (T, N, C)."""
        if not len(times):
            return
        env: dict[str, Any] = {TIME_NAME: times[:, None], **self.params}
        for name, (a, b) in self.columns.items():
            if a >= 0:
                env[name] = chunk[:, :, a]
        with np.errstate(all="ignore"):  # a NaN metric says what happened; the run reports its faults
            for name, m in self.metrics.items():
                for red, (_, inner) in zip(self.reductions[name], m.reducers):
                    v = np.asarray(inner(env), dtype=float)
                    red.add(times, np.broadcast_to(v, (len(times), self.n)) if v.ndim < 2 else v)

    def values(self) -> dict[str, np.ndarray]:
        """Each metric's value per instance, (N,)."""
        out = {}
        with np.errstate(all="ignore"):
            for name, m in self.metrics.items():
                env = {_SLOT.format(i): r.value() for i, r in enumerate(self.reductions[name])}
                env.update(self.params)
                out[name] = np.broadcast_to(np.asarray(m.outer(env), dtype=float), (self.n,)).copy()
        return out
