"""Counter-based Gaussian noise: one definition, bit for bit the same on every backend.

`gaussian(seed, sample, element)` is a standard normal number that is a pure function of
three whole numbers (no generator state), so a run repeats exactly, a snapshot replays the
same noise and a batch of N instances equals N separate runs. It is written once, with
operators and ``np.where`` only, and runs unchanged on numpy arrays (the interpreter) and on
traced values (`engine/model/trace.py`: the fused scalar, batch and numba code):

- the counters are hashed with chained splitmix64 (uint64 add, multiply, xor and shifts,
  all mod 2**64) into two 53-bit integers m1, m2;
- Box-Muller turns u1 = (m1 + 1) 2**-53 in (0, 1] and u2 = m2 2**-53 in [0, 1) into
  ``z = sqrt(-2 ln u1) cos(2 pi u2)``.

The logarithm and the cosine are computed here from +, -, *, / and sqrt alone (IEEE 754
rounds each of those the same in numpy, CPython and numba, where a library's log or cos may
differ by an ulp): ln by exact scaling to [sqrt(2)/2, sqrt(2)] and the atanh series, cos by
the exact quadrant of u2 (its top two bits) and Taylor polynomials on [0, pi/4]. Both are
accurate to a few ulps; the noise is *defined* by this code, not by a C library.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .trace import Node, Traced, broadcast_cells

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_U = {k: np.uint64(k) for k in (1, 11, 27, 30, 31, 62)}
_LOW51 = np.uint64(2 ** 51 - 1)
_LN2 = math.log(2.0)
_SQRT2 = math.sqrt(2.0)
#: atanh(s) / s = sum s^(2k) / (2k + 1), k = 0..10: |s| <= 0.1716, the rest is below 2e-17
_ATANH = [1.0 / (2 * k + 1) for k in range(11)]
#: sin x / x and cos x as polynomials in x^2 on [0, pi/4] (Taylor; the rest below 6e-17)
_SIN = [(-1.0) ** k / math.factorial(2 * k + 1) for k in range(9)]
_COS = [(-1.0) ** k / math.factorial(2 * k) for k in range(10)]


def _u64(v: Any) -> Any:
    return v.astype(np.uint64) if isinstance(v, Traced) else np.asarray(v).astype(np.uint64)


def splitmix64(x: Any) -> Any:
    """The splitmix64 finaliser of uint64 values: a bijective avalanche hash (mod 2**64)."""
    with np.errstate(over="ignore"):          # numpy scalars warn when uint64 arithmetic wraps
        x = x + _GOLDEN
        x = (x ^ (x >> _U[30])) * _MIX1
        x = (x ^ (x >> _U[27])) * _MIX2
        return x ^ (x >> _U[31])


def _horner(coefficients: list[float], x: Any) -> Any:
    out = coefficients[-1]
    for c in coefficients[-2::-1]:
        out = out * x + c
    return out


def _log_of_count(v: Any) -> Any:
    """ln(v 2**-53) for whole numbers 1 <= v <= 2**53 held as float64 (exact)."""
    x, e = v, 0.0
    for k in (32, 16, 8, 4, 2, 1):          # v = x 2**e with x in [1, 2): scaling by 2**-k is exact
        big = x >= 2.0 ** k
        x = np.where(big, x * 2.0 ** -k, x)
        e = e + np.where(big, float(k), 0.0)
    big = x > _SQRT2                          # x in [sqrt(2)/2, sqrt(2)]
    x = np.where(big, x * 0.5, x)
    e = e + np.where(big, 1.0, 0.0)
    s = (x - 1.0) / (x + 1.0)                 # ln x = 2 atanh(s)
    return 2.0 * s * _horner(_ATANH, s * s) + (e - 53.0) * _LN2


def _cos_of_turn(bits: Any) -> Any:
    """cos(2 pi u) for u = (bits >> 11) 2**-53, bits uint64: the quadrant q is the top two
    bits, the rest r in [0, 1) the position in it (exactly), so 2 pi u = pi/2 (q + r)."""
    q = bits >> _U[62]
    r = ((bits >> _U[11]) & _LOW51).astype(np.float64) * 2.0 ** -51
    a = np.minimum(r, 1.0 - r)                # cos(pi/2 r) = sin(pi/2 (1 - r)): a in [0, 1/2]
    x = a * (math.pi / 2.0)
    x2 = x * x
    sin_a, cos_a = x * _horner(_SIN, x2), _horner(_COS, x2)
    upper = r > 0.5
    c = np.where(upper, sin_a, cos_a)         # cos(pi/2 r)
    s = np.where(upper, cos_a, sin_a)         # sin(pi/2 r)
    return np.where(q == _U[1], -s, np.where(q == np.uint64(2), -c, np.where(q == np.uint64(3), s, c)))


def normal_of_counters(s: Any, j: Any, e: Any) -> Any:
    """The standard normal number of uint64 counters seed s, sample j, element e (numpy
    arrays or traced values): the definition every backend runs (see the module docstring)."""
    e2 = e << _U[1]
    key = splitmix64(splitmix64(s) ^ j)
    h1 = splitmix64(key ^ e2)
    h2 = splitmix64(key ^ (e2 | _U[1]))
    u1_count = (h1 >> _U[11]).astype(np.float64) + 1.0
    return np.sqrt(-2.0 * _log_of_count(u1_count)) * _cos_of_turn(h2)


def gaussian(seed: Any, sample: Any, element: Any) -> Any:
    """Standard normal numbers, one per broadcast (seed, sample, element) triple of whole
    numbers >= 0 (numpy arrays, Python numbers or traced values; e.g. seeds ``(N, 1)`` and
    elements ``(3,)`` give ``(N, 3)``). See the module docstring for the definition.

    Traced, each number is one ``gaussian`` node of its three uint64 counters: generated code
    calls `normal_of_counters` (batch code) or a function derived from it by tracing
    (scalar and numba code, engine/plan/tracegen.py), so its ~150 operations are written once
    per module, not once per draw."""
    s, j, e = (_u64(v) for v in (seed, sample, element))
    traced = [v for v in (s, j, e) if isinstance(v, Traced)]
    if not traced:
        return normal_of_counters(s, j, e)
    n = traced[0].n
    cells, batched = broadcast_cells((s, j, e), n)
    out = np.empty(cells[0].shape, dtype=object)
    for idx in np.ndindex(out.shape):
        args = tuple(c[idx] for c in cells)
        if all(a.op == "lit" for a in args):
            value = normal_of_counters(*(np.uint64(a.value) for a in args))
            out[idx] = Node("lit", (), np.float64, float(value))
        else:
            out[idx] = Node("gaussian", args, np.float64)
    return Traced(out, n, batched)
