"""Continuous blocks: Integrator, Derivative, FirstOrderLag, TransferFunction, StateSpace.

Each keeps its state in the engine's state vector; the compute functions are pure
numpy over a leading batch axis of N instances. Time is in seconds.
"""
from __future__ import annotations

from typing import Annotated, Any, Optional

import numpy as np
from pydantic import Field, model_validator

from blockrun.engine import (Block, Bounds, Matrix, ParamsModel, Port, Scalar, ScalarOrVector, ShapeError, Vector,
                             broadcast, lift, ops, register)
from blockrun.engine.model.block import shape_text
from blockrun.engine.model.params import field_error


def _fit(a: np.ndarray, shape: tuple) -> np.ndarray:
    """A fresh array of `shape` from `a` (never a view of an engine buffer)."""
    return np.broadcast_to(lift(a, len(shape)), shape).astype(np.float64)


# ----------------------------------------------------------------------------------------------


class _IntegratorParams(ParamsModel):
    initial: ScalarOrVector = Field(0.0, description="initial state x(0) (scalar, or a vector) [unit of out]")
    lower: Optional[Scalar] = Field(None, description="lower limit of the state, none if omitted [unit of out]")
    upper: Optional[Scalar] = Field(None, description="upper limit of the state, none if omitted [unit of out]")

    @model_validator(mode="after")
    def _limits(self) -> "_IntegratorParams":
        lo = -np.inf if self.lower is None else self.lower
        hi = np.inf if self.upper is None else self.upper
        if lo > hi:
            raise field_error(self, "upper", f"lower ({self.lower}) must be <= upper ({self.upper})")
        x0 = np.asarray(self.initial, dtype=float)
        if np.any(x0 < lo) or np.any(x0 > hi):
            # point at initial if it was given, else at the limit it lies outside of
            blame = "initial" if "initial" in self.model_fields_set else "lower" if np.any(x0 < lo) else "upper"
            raise field_error(self, blame, f"initial ({self.initial}) must lie inside [lower, upper] = [{lo}, {hi}]")
        return self


@register
class Integrator(Block):
    """Integrate the input: ``dx/dt = in``, ``out = x``, ``x(0) = initial``.

    With limits, x stays in ``[lower, upper]``: ``dx/dt = 0`` where ``x >= upper`` and
    ``in > 0`` or ``x <= lower`` and ``in < 0``, the state is clipped after each step and
    ``out = clip(x, lower, upper)`` (a saturating, anti-windup integrator, like Simulink's).

    Ports: ``in`` (float, scalar or vector; no feedthrough) -> ``out`` (float, broadcast of
    ``in`` and ``initial``). Units: out has the unit of in times seconds.
    Limits are fixed for the whole batch; ``initial`` may vary per instance.
    """

    family = "continuous"
    inputs = (Port("in", feedthrough=False),)
    outputs = (Port("out"),)
    Params = _IntegratorParams
    broadcast_params = ("initial",)

    def __init__(self, params: ParamsModel) -> None:
        super().__init__(params)
        self.limited = params.lower is not None or params.upper is not None

    @property
    def has_project(self) -> bool:
        """Only a limited integrator clips its state after a step."""
        return self.limited

    def fallback_shapes(self):
        return [self.param_shape("initial")]

    def state_shape(self, p):
        return p.out_shapes[0]

    def initial_state(self, p):
        return p.initial

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        p.lo = -np.inf if self.params.lower is None else float(self.params.lower)
        p.hi = np.inf if self.params.upper is None else float(self.params.upper)
        return p

    def output(self, t, u, x, xd, p):
        return np.clip(x, p.lo, p.hi) if self.limited else x

    def derivative(self, t, u, x, xd, p):
        du = _fit(u[0], x.shape)
        if not self.limited:
            return du
        blocked = ((x >= p.hi) & (du > 0)) | ((x <= p.lo) & (du < 0))
        return np.where(blocked, 0.0, du)

    def project(self, x, p):
        return np.clip(x, p.lo, p.hi) if self.limited else x


# ----------------------------------------------------------------------------------------------


@register
class Derivative(Block):
    """Time derivative of the input, ``(in(t_k) - in(t_k-1)) / dt`` held over each step: the kick is conserved.

    Over each step [t_k, t_k+1) the output is the backward difference at the step's start,
    ``out = (in(t_k) - in(t_k-1)) / dt``, computed once at t_k and held over every stage of
    the solver (as a sampled block holds between hits; dt is the diagram's step). Over the
    first step, [0, dt), ``out = 0`` (no previous sample), as Simulink's initial output.

    Conserved kick, on every solver: the output's integral over [0, t_n+1] is exactly (to
    rounding) ``in(t_n) - in(0)``; in the recorded samples, ``dt * (out(t_0) + ... +
    out(t_n)) = in(t_n) - in(0)``. An `Integrator` (initial 0) fed by a Derivative therefore
    reads ``in(t_n-1) - in(0)`` at t_n: a Step of height 2 at t_k gives ``out = 2 / dt`` over
    [t_k, t_k+1) and the Integrator reads exactly 2 from t_k+1 on.

    Accuracy: ``out(t_k) = in'(t_k) - (dt / 2) in''(t_k) + O(dt^2)``, first order; the held
    value is the input's slope over the previous step, so what follows sees the derivative one
    step late and a diagram with a Derivative converges at first order on every solver, RK4
    included (docs/semantics.md says why no kick-conserving derivative can do better). It
    amplifies noise by ~1/dt: prefer a filtered derivative (a `TransferFunction`
    ``s / (tau s + 1)``) or a state you already integrate.

    Ports: ``in`` (float, scalar or vector) -> ``out`` (float, same shape).
    Units: out has the unit of in per second.
    Discrete state: one float array ``(n + 1,)`` (``(2,)`` for a scalar input): ``in(t_k-1)``
    (n elements), then a flag, 1.0 once a sample is stored (0.0 until the first update).
    """

    family = "continuous"
    inputs = (Port("in"),)
    outputs = (Port("out"),)
    # The output is one value per step, held over the solver's stages: the solver's
    # weights sum to 1, so every solver integrates it to exactly (in(t_k) - in(t_k-1)).
    holds_within_step = True

    def dstate_shape(self, p):
        shape = p.out_shapes[0]
        return (shape[0] + 1,) if shape else (2,)

    def initial_dstate(self, p):
        return np.zeros(self.dstate_shape(p))

    def output(self, t, u, x, xd, p):
        uk = u[0]
        u_prev = xd[:, :-1] if uk.ndim > 1 else xd[:, 0]
        # divided by the step dt, not by t_k - t_k-1 (which rounds further off dt as t grows),
        # so that dt * out is the input's change to rounding at any time
        rate = (uk - u_prev) / p.base_dt
        return np.where(lift(xd[:, -1] > 0, uk.ndim), rate, 0.0)

    def update(self, t, u, x, xd, p):
        uk = u[0].reshape(p.batch_size, -1)
        return np.concatenate([uk, np.ones((p.batch_size, 1))], axis=1)


# ----------------------------------------------------------------------------------------------


class _LagParams(ParamsModel):
    time_constant: Annotated[Scalar, Bounds(gt=0, unit="s")] = Field(1.0, description="time constant tau, > 0 [s]")
    gain: ScalarOrVector = Field(1.0, description="static gain K (scalar or vector) [output unit / input unit]")
    initial: ScalarOrVector = Field(0.0, description="initial output x(0) (scalar or vector) [output unit]")


@register
class FirstOrderLag(Block):
    """First-order lag ``K / (tau s + 1)``: ``dx/dt = (gain * in - x) / time_constant``, ``out = x``.

    Ports: ``in`` (float, scalar or vector; no feedthrough) -> ``out`` (float, broadcast of
    ``in``, ``gain`` and ``initial``). Units: time_constant in seconds; out has the unit of
    gain times in.
    """

    family = "continuous"
    inputs = (Port("in", feedthrough=False),)
    outputs = (Port("out"),)
    Params = _LagParams
    broadcast_params = ("time_constant", "gain", "initial")

    def fallback_shapes(self):
        return [broadcast(self.param_shape("gain"), self.param_shape("initial"))]

    def state_shape(self, p):
        return p.out_shapes[0]

    def initial_state(self, p):
        return p.initial

    def output(self, t, u, x, xd, p):
        return x

    def derivative(self, t, u, x, xd, p):
        return (p.gain * lift(u[0], x.ndim) - x) / p.time_constant


# ----------------------------------------------------------------------------------------------


def _times_fast_pole(den: list[float], times: int, tau: float = 0.01) -> list[float]:
    """`den` multiplied by (tau s + 1) `times` times (coefficients, highest power first)."""
    out = list(den)
    for _ in range(times):
        out = [round(v, 12) for v in np.polymul(out, [tau, 1.0]).tolist()]
    return out


class _TFParams(ParamsModel):
    num: Vector = Field(..., description="numerator coefficients, highest power of s first; "
                                         "that of s^k in [output unit s^k / input unit]")
    den: Vector = Field(..., description="denominator coefficients, highest power of s first; den[0] != 0; "
                                         "that of s^k in [s^k]")
    initial: Optional[Vector] = Field(None, description="initial state of the controllable canonical "
                                                        "realization (len(den) - 1 values); zeros if omitted "
                                                        "[state unit]")

    @model_validator(mode="after")
    def _proper(self) -> "_TFParams":
        num, den = self.num, self.den
        if len(den) == 1:
            raise field_error(self, "den", "den has one coefficient: this transfer function is a pure gain "
                                           "with no state; use a Gain block instead")
        if not den or den[0] == 0:
            raise field_error(self, "den", f"den must be a non-empty list whose first (highest-power) "
                                           f"coefficient is nonzero, got {den}")
        if not num:
            raise field_error(self, "num", "num must have at least one coefficient")
        if len(num) > len(den):
            extra = len(num) - len(den) + 1
            raise field_error(self, "num", f"the transfer function must be proper: len(num) = {len(num)} "
                                           f"must be <= len(den) = {len(den)}",
                              hint=f"add {extra} fast pole{'s' if extra > 1 else ''}: multiply den by "
                                   f"(tau s + 1){'^' + str(extra) if extra > 1 else ''} with tau well below "
                                   f"the time scales of interest, e.g. den: {_times_fast_pole(den, extra)} "
                                   "for tau = 0.01")
        if self.initial is not None and len(self.initial) != len(den) - 1:
            raise field_error(self, "initial", f"initial must have len(den) - 1 = {len(den) - 1} values, "
                                               f"got {len(self.initial)}")
        return self


@register
class TransferFunction(Block):
    """Linear SISO transfer function ``out/in = num(s) / den(s)`` (coefficients highest power first).

    Realized in controllable canonical form with n = len(den) - 1 states, after dividing by
    den[0]: with ``den = [1, a1..an]`` and num padded to ``[b0, b1..bn]``,
    ``dx/dt = A x + B in``, ``out = C x + D in`` where A's first row is ``[-a1 .. -an]`` and its
    subdiagonal is ones, ``B = [1, 0 .. 0]``, ``C = [b1 - a1 b0 .. bn - an b0]``, ``D = b0``.
    So ``x_n`` is w with ``den(d/dt) w = in`` and ``x_1 = w^(n-1)`` (scipy's tf2ss convention).
    ``in`` is direct feedthrough only when D != 0 (len(num) == len(den) and num[0] != 0).

    Ports: ``in`` (float, scalar) -> ``out`` (float, scalar). Units: s is in 1/s.
    num and den may vary per batch instance (same lengths); ``initial`` is fixed for the batch.
    """

    example = {"num": [1.0], "den": [1.0, 1.0]}

    family = "continuous"
    outputs = (Port("out", shape=()),)
    Params = _TFParams

    def _feedthrough(self) -> bool:
        return len(self.params.num) == len(self.params.den) and self.params.num[0] != 0

    def input_ports(self):
        return (Port("in", shape=(), feedthrough=self._feedthrough()),)

    def infer_shapes(self, in_shapes):
        if in_shapes[0] not in (None, ()):
            raise ShapeError(f"TransferFunction takes a scalar input, got a {in_shapes[0]} signal", "in",
                             "use StateSpace for several inputs, or one TransferFunction per element")
        return [()]

    def fallback_shapes(self):
        return [()]

    def state_shape(self, p):
        return (len(self.params.den) - 1,)

    def initial_state(self, p):
        n = len(self.params.den) - 1
        return np.zeros(n) if self.params.initial is None else np.asarray(self.params.initial, dtype=float)

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        den = np.asarray(p.den, dtype=float).reshape(n, -1)
        num = np.asarray(p.num, dtype=float).reshape(n, -1)
        k = den.shape[1] - 1
        b = np.concatenate([np.zeros((n, k + 1 - num.shape[1])), num], axis=1) / den[:, :1]
        a = den[:, 1:] / den[:, :1]
        p.D = b[:, 0].copy()
        p.C = b[:, 1:] - a * p.D[:, None]
        p.A = np.zeros((n, k, k))
        p.A[:, 0, :] = -a
        p.A[:, 1:, :-1] += np.eye(k - 1)
        p.B = np.zeros((n, k))
        p.B[:, 0] = 1.0
        p.AB = np.concatenate([p.A, p.B[:, :, None]], axis=2)  # dx = [A | B] [x; u]
        p.feedthrough = self._feedthrough()
        if not p.feedthrough and np.any(p.D != 0):
            raise ValueError("TransferFunction: some batch instances have D = num[0]/den[0] != 0 but the "
                             "first has D = 0, so the input was declared without feedthrough; give every "
                             "instance the same zero pattern of num[0]")
        return p

    # the products in order, zero coefficients left out (ops.dot): rows 2.. of A are a shift
    def output(self, t, u, x, xd, p):
        y = ops.dot(p.C, x)
        return y + p.D * u[0] if p.feedthrough else y

    def derivative(self, t, u, x, xd, p):
        xu = np.concatenate([x, u[0][:, None]], axis=1)
        return np.stack([ops.dot(p.AB[:, i], xu) for i in range(x.shape[1])], axis=1)


# ----------------------------------------------------------------------------------------------


def _dims(p: Any, name: str) -> tuple[int, int]:
    """(rows, cols) of the list-of-rows matrix `name` of params `p`; rejects ragged or empty matrices."""
    m = getattr(p, name)
    if not m or not m[0]:
        raise field_error(p, name, f"{name} must be a non-empty matrix (a list of rows)")
    cols = {len(r) for r in m}
    if len(cols) != 1:
        raise field_error(p, name, f"{name} has rows of different lengths {sorted(cols)}: "
                                   "every row needs the same count")
    return len(m), len(m[0])


class _SSParams(ParamsModel):
    A: Matrix = Field(..., description="state matrix, n x n [1/s]")
    B: Matrix = Field(..., description="input matrix, n x m [state unit / (input unit s)]")
    C: Matrix = Field(..., description="output matrix, p x n [output unit / state unit]")
    D: Optional[Matrix] = Field(None, description="feedthrough matrix, p x m; zeros if omitted "
                                                  "[output unit / input unit]")
    initial: Optional[Vector] = Field(None, description="initial state x(0), n values; zeros if omitted [state unit]")

    @model_validator(mode="after")
    def _shapes(self) -> "_SSParams":
        n, n2 = _dims(self, "A")
        if n != n2:
            raise field_error(self, "A", f"A must be square (n x n), got {n} x {n2}")
        nb, m = _dims(self, "B")
        if nb != n:
            raise field_error(self, "B", f"B must be n x m with n = {n} rows (A is {n} x {n}), got {nb} x {m}")
        pc, nc = _dims(self, "C")
        if nc != n:
            raise field_error(self, "C", f"C must be p x n with n = {n} columns (A is {n} x {n}), got {pc} x {nc}")
        if self.D is not None:
            pd, md = _dims(self, "D")
            if (pd, md) != (pc, m):
                raise field_error(self, "D", f"D must be p x m = {pc} x {m} (C has {pc} rows, B has {m} "
                                             f"columns), got {pd} x {md}")
        if self.initial is not None and len(self.initial) != n:
            raise field_error(self, "initial", f"initial must have n = {n} values (A is {n} x {n}), "
                                               f"got {len(self.initial)}")
        return self


@register
class StateSpace(Block):
    """Linear state-space system: ``dx/dt = A x + B in``, ``out = C x + D in``, ``x(0) = initial``.

    Ports: ``in`` (float; scalar when B has one column, else a vector of B's m columns) ->
    ``out`` (float; scalar when C has one row, else a vector of C's p rows). ``in`` is direct
    feedthrough only when some entry of D is nonzero. Units: those of the matrices (A in 1/s).
    A, B and C may vary per batch instance (same sizes); D and ``initial`` are fixed for the batch.
    """

    example = {"A": [[-1.0]], "B": [[1.0]], "C": [[1.0]]}

    family = "continuous"
    Params = _SSParams

    def _sizes(self) -> tuple[int, int, int]:
        return len(self.params.A), len(self.params.B[0]), len(self.params.C)

    def _feedthrough(self) -> bool:
        return self.params.D is not None and bool(np.any(np.asarray(self.params.D) != 0))

    def input_ports(self):
        m = self._sizes()[1]
        return (Port("in", shape=() if m == 1 else (m,), feedthrough=self._feedthrough()),)

    def output_ports(self):
        q = self._sizes()[2]
        return (Port("out", shape=() if q == 1 else (q,)),)

    def infer_shapes(self, in_shapes):
        want = self.input_ports()[0].shape
        if in_shapes[0] is not None and tuple(in_shapes[0]) != want:
            raise ShapeError(f"StateSpace input must be a {shape_text(want)} (B has {self._sizes()[1]} "
                             f"columns), got a {shape_text(in_shapes[0])}", "in",
                             "make B's column count match the input's length")
        return self.fallback_shapes()

    def fallback_shapes(self):
        return [self.output_ports()[0].shape]

    def state_shape(self, p):
        return (self._sizes()[0],)

    def initial_state(self, p):
        n = self._sizes()[0]
        return np.zeros(n) if self.params.initial is None else np.asarray(self.params.initial, dtype=float)

    def bind(self, values, n, dt, shapes):
        p = super().bind(values, n, dt, shapes)
        nx, m, q = self._sizes()
        p.A = np.asarray(p.A, dtype=float).reshape(n, nx, nx)
        p.B = np.asarray(p.B, dtype=float).reshape(n, nx, m)
        p.C = np.asarray(p.C, dtype=float).reshape(n, q, nx)
        d = np.zeros((q, m)) if self.params.D is None else np.asarray(self.params.D, dtype=float)
        p.D = np.array(np.broadcast_to(d, (n, q, m)))
        p.feedthrough = self._feedthrough()
        return p

    # each row's products added in order, zero coefficients left out (ops.dot)
    @staticmethod
    def _product(m: Any, v: Any) -> Any:
        return np.stack([ops.dot(m[:, i], v) for i in range(m.shape[1])], axis=1)

    def output(self, t, u, x, xd, p):
        y = self._product(p.C, x)
        if p.feedthrough:
            y = y + self._product(p.D, u[0].reshape(p.batch_size, -1))
        return y.reshape((p.batch_size, *p.out_shapes[0]))

    def derivative(self, t, u, x, xd, p):
        return self._product(p.A, x) + self._product(p.B, u[0].reshape(p.batch_size, -1))
