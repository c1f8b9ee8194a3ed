"""CSV lines of a float table in C: every number the text Python's ``repr`` gives it.

`csv_lines` is `blockrun.engine.output.writers.csv_lines` (``",".join(map(repr, row))``, as
ASCII bytes) done by a small C library, about fifteen times faster: the run's signals.csv, 25,001 rows of 22
doubles for quad_fl, is otherwise most of a whole command on the C or numba backend.

The digits are the shortest that read back as exactly the same double, the nearest to it when
several are as short (the Ryu algorithm, Ulf Adams, PLDI 2018: a 64-bit fixed-point product
with a 125-bit power of five, then removing digits while the interval of doubles that read
back as the same value still holds the shorter number), and the layout is ``repr``'s: fixed
notation for decimal exponents from -4 to 16 (``0.0001``, ``1234567890123456.0``, always a
digit after the point), else ``1e-05``, ``1.5e+300`` (two exponent digits at least); ``-0.0``,
``nan``, ``inf``, ``-inf``. The powers of five are computed here with Python's integers when
the source is made. tests/engine/test_csv_writer.py compares it with ``repr`` on a million
random doubles and the hard cases.

The library is built once per compiler into the C backend's private cache folder
(engine/backends/clibrary.py). Without a compiler, or when it fails to build or load,
`formatter()` gives the Python writer.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
from typing import Callable

import numpy as np

POW5_BITS = 125        # the powers of five (and their inverses) are kept to this many bits
INV_TABLE = 342        # 5^-q for 0 <= q < INV_TABLE (e2 >= 0)
POS_TABLE = 326        # 5^i  for 0 <= i < POS_TABLE (e2 < 0)
MAX_TEXT = 24          # the longest text of a double: -2.2250738585072014e-308
SLACK = 64             # bytes past the last text that format_double may write (it writes up to 40 from a text's start)
VERSION = "4"          # of the C below: part of the library's cache key


def _pow5bits(e: int) -> int:
    """ceil(log2(5^e)) for e >= 1 (1 for e = 0), as the C computes it."""
    return ((e * 1217359) >> 19) + 1


def _table() -> str:
    """The C arrays of 125-bit powers of five: POW5_INV[q] = floor(2^k / 5^q) + 1 with
    k = pow5bits(q) - 1 + 125, and POW5[i] = 5^i scaled to 125 bits (floor), as (low, high)."""
    rows_inv, rows_pos = [], []
    for q in range(INV_TABLE):
        v = (1 << (_pow5bits(q) - 1 + POW5_BITS)) // 5 ** q + 1
        rows_inv.append(f"{{{v & (2**64 - 1)}u, {v >> 64}u}}")
    for i in range(POS_TABLE):
        p, shift = 5 ** i, _pow5bits(i) - POW5_BITS
        v = p >> shift if shift >= 0 else p << -shift
        rows_pos.append(f"{{{v & (2**64 - 1)}u, {v >> 64}u}}")
    return (f"static const uint64_t POW5_INV[{INV_TABLE}][2] = {{\n  " + ",\n  ".join(rows_inv) + "\n};\n"
            f"static const uint64_t POW5[{POS_TABLE}][2] = {{\n  " + ",\n  ".join(rows_pos) + "\n};\n")


_C = r"""
#include <stdint.h>
#include <string.h>

typedef unsigned __int128 u128;

static inline int pow5bits(int32_t e) { return (int)(((uint32_t)e * 1217359u) >> 19) + 1; }
static inline uint32_t log10pow2(int32_t e) { return ((uint32_t)e * 78913u) >> 18; }
static inline uint32_t log10pow5(int32_t e) { return ((uint32_t)e * 732923u) >> 20; }

static inline int multiple_of_pow5(uint64_t v, uint32_t p) {
    uint32_t count = 0;
    while (v % 5 == 0 && count < p) { v /= 5; ++count; }
    return count >= p;
}
static inline int multiple_of_pow2(uint64_t v, uint32_t p) { return (v & ((1ull << p) - 1)) == 0; }

/* (m * mul) >> j, mul a 128-bit (low, high) pair, j >= 64 */
static inline uint64_t mul_shift(uint64_t m, const uint64_t *mul, int32_t j) {
    u128 b0 = (u128)m * mul[0];
    u128 b2 = (u128)m * mul[1];
    return (uint64_t)(((b0 >> 64) + b2) >> (j - 64));
}

/* The shortest decimal digits of a finite nonzero double: *out * 10^(return value). */
static int shortest(uint64_t mantissa, uint32_t exponent, uint64_t *out) {
    int32_t e2;
    uint64_t m2;
    if (exponent == 0) { e2 = 1 - 1023 - 52 - 2; m2 = mantissa; }
    else { e2 = (int32_t)exponent - 1023 - 52 - 2; m2 = (1ull << 52) | mantissa; }
    const int even = (m2 & 1) == 0;
    const uint64_t mv = 4 * m2;
    const uint32_t mm_shift = mantissa != 0 || exponent <= 1;
    uint64_t vr, vp, vm;
    int32_t e10;
    int vm_zeros = 0, vr_zeros = 0;
    if (e2 >= 0) {
        const uint32_t q = log10pow2(e2) - (e2 > 3);
        e10 = (int32_t)q;
        const int32_t k = POW5_BITS_C + pow5bits((int32_t)q) - 1;
        const int32_t i = -e2 + (int32_t)q + k;
        vr = mul_shift(mv, POW5_INV[q], i);
        vp = mul_shift(mv + 2, POW5_INV[q], i);
        vm = mul_shift(mv - 1 - mm_shift, POW5_INV[q], i);
        if (q <= 21) {
            if (mv % 5 == 0) vr_zeros = multiple_of_pow5(mv, q);
            else if (even) vm_zeros = multiple_of_pow5(mv - 1 - mm_shift, q);
            else vp -= multiple_of_pow5(mv + 2, q);
        }
    } else {
        const uint32_t q = log10pow5(-e2) - (-e2 > 1);
        e10 = (int32_t)q + e2;
        const int32_t i = -e2 - (int32_t)q;
        const int32_t k = pow5bits(i) - POW5_BITS_C;
        const int32_t j = (int32_t)q - k;
        vr = mul_shift(mv, POW5[i], j);
        vp = mul_shift(mv + 2, POW5[i], j);
        vm = mul_shift(mv - 1 - mm_shift, POW5[i], j);
        if (q <= 1) {
            vr_zeros = 1;
            if (even) vm_zeros = mm_shift == 1;
            else --vp;
        } else if (q < 63) {
            vr_zeros = multiple_of_pow2(mv, q);
        }
    }
    int32_t removed = 0;
    uint32_t last = 0;
    uint64_t output;
    if (vm_zeros || vr_zeros) {
        for (;;) {
            const uint64_t vp10 = vp / 10, vm10 = vm / 10;
            if (vp10 <= vm10) break;
            vm_zeros &= vm % 10 == 0;
            vr_zeros &= last == 0;
            last = (uint32_t)(vr % 10);
            vr /= 10; vp = vp10; vm = vm10; ++removed;
        }
        if (vm_zeros) {
            while (vm % 10 == 0) {
                vr_zeros &= last == 0;
                last = (uint32_t)(vr % 10);
                vr /= 10; vp /= 10; vm /= 10; ++removed;
            }
        }
        if (vr_zeros && last == 5 && vr % 2 == 0) last = 4;  /* an exact tie: to even */
        output = vr + ((vr == vm && (!even || !vm_zeros)) || last >= 5);
    } else {
        int round_up = 0;
        if (vp / 100 > vm / 100) {
            round_up = vr % 100 >= 50;
            vr /= 100; vp /= 100; vm /= 100; removed += 2;
        }
        for (;;) {
            const uint64_t vp10 = vp / 10, vm10 = vm / 10;
            if (vp10 <= vm10) break;
            round_up = vr % 10 >= 5;
            vr /= 10; vp = vp10; vm = vm10; ++removed;
        }
        output = vr + (vr == vm || round_up);
    }
    *out = output;
    return e10 + removed;
}

/* The repr of `d` at `p`; returns the end. It may write up to 40 bytes from `p` (the text is
   at most 24; what follows the end is written over by the next text). */
static char *format_double(double d, char *p) {
    uint64_t bits;
    memcpy(&bits, &d, 8);
    const int negative = (int)(bits >> 63);
    const uint64_t mantissa = bits & ((1ull << 52) - 1);
    const uint32_t exponent = (uint32_t)((bits >> 52) & 0x7ff);
    if (exponent == 0x7ff) {
        if (mantissa) { memcpy(p, "nan", 3); return p + 3; }
        if (negative) *p++ = '-';
        memcpy(p, "inf", 3);
        return p + 3;
    }
    if (negative) *p++ = '-';
    if (exponent == 0 && mantissa == 0) { memcpy(p, "0.0", 3); return p + 3; }
    uint64_t digits;
    const int32_t e = shortest(mantissa, exponent, &digits);
    /* The digits end at buf + 20, written from the last, two at a time; the copies below are of
       fixed sizes (moves, not calls) and may write past the text's end (the caller's buffer
       has room) and read past the digits (buf has room): only the text's bytes are kept. */
    char buf[48];
    char *q = buf + 20;
    while (digits >= 100) {
        const uint32_t r = (uint32_t)(digits % 100);
        digits /= 100;
        q -= 2; memcpy(q, DIGIT_PAIRS + 2 * r, 2);
    }
    if (digits >= 10) { q -= 2; memcpy(q, DIGIT_PAIRS + 2 * digits, 2); }
    else *--q = (char)('0' + digits);
    const int n = (int)(buf + 20 - q);
    const char *s = q;
    const int32_t point = n + e;  /* the value is 0.<s> * 10^point */
    if (point <= -4 || point > 16) {
        *p++ = s[0];
        if (n > 1) { *p++ = '.'; memcpy(p, s + 1, 16); p += n - 1; }
        *p++ = 'e';
        int32_t x = point - 1;
        if (x < 0) { *p++ = '-'; x = -x; } else *p++ = '+';
        if (x >= 100) { *p++ = (char)('0' + x / 100); x %= 100; *p++ = (char)('0' + x / 10); }
        else { *p++ = (char)('0' + x / 10); }
        *p++ = (char)('0' + x % 10);
    } else if (point <= 0) {
        memcpy(p, "0.0000", 6); p += 2 - point;  /* 0. and up to four zeros */
        memcpy(p, s, 20); p += n;
    } else if (point >= n) {
        memcpy(p, s, 20); p += n;
        memcpy(p, "0000000000000000", 16); p += point - n;
        *p++ = '.'; *p++ = '0';
    } else {
        memcpy(p, s, 20);
        memcpy(p + point + 1, s + point, 20);
        p[point] = '.';
        p += n + 1;
    }
    return p;
}

/* The CSV lines of a C-ordered rows x cols table into `out` (at least rows*(cols+1)*(MAX+1)
   bytes and SLACK more: format_double writes past a text's end), each row after first[r]
   when `first` is not NULL (a time column kept apart); returns their length. */
int64_t br_csv_lines(const double *first, const double *table, int64_t rows, int64_t cols, char *out) {
    char *p = out;
    for (int64_t r = 0; r < rows; ++r) {
        const double *row = table + r * cols;
        if (first != 0) {
            p = format_double(first[r], p);
            *p++ = cols > 0 ? ',' : '\n';
        }
        for (int64_t c = 0; c < cols; ++c) {
            p = format_double(row[c], p);
            *p++ = c + 1 < cols ? ',' : '\n';
        }
        if (cols == 0 && first == 0) *p++ = '\n';
    }
    return (int64_t)(p - out);
}
"""


def source() -> str:
    """The C of the formatter, its tables included."""
    pairs = "".join(f"{i:02d}" for i in range(100))
    return ("#include <stdint.h>\n" + f"#define POW5_BITS_C {POW5_BITS}\n"
            + f'static const char DIGIT_PAIRS[201] = "{pairs}";\n' + _table() + _C)


@functools.lru_cache(maxsize=1)
def _library() -> Callable | None:
    from .ccompile import CompilerUnavailable, identity
    from .clibrary import load_library
    try:
        key = hashlib.sha256(f"csvtext {VERSION}\0{identity()}".encode()).hexdigest()
        lib = load_library(source(), key)
    except (CompilerUnavailable, OSError):  # no compiler, or a library that does not load: the Python writer
        return None
    fn = lib.br_csv_lines
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p]
    fn.restype = ctypes.c_int64
    return fn


def csv_lines(table: np.ndarray, first: np.ndarray | None = None) -> memoryview | bytes:
    """The rows of a 2-D table as CSV lines in ASCII, each number as ``repr`` writes it (see the
    module), each row after its value in `first` when given (the time column, not joined to the
    table first); the Python writer's bytes when the library is not there. The C text is a view
    of the buffer it was written into: a binary file writes it without a copy."""
    fn = _library()
    t = np.ascontiguousarray(table, dtype=np.float64)
    if fn is None or t.ndim != 2:
        from ..output.writers import csv_lines as python_lines
        return python_lines(t, first)
    rows, cols = t.shape
    head = None
    if first is not None:
        head = np.ascontiguousarray(first, dtype=np.float64).reshape(-1)
        if len(head) != rows:
            raise ValueError(f"first column: {len(head)} values for {rows} rows")
    width = cols + (head is not None)
    buf = np.empty(rows * (width * (MAX_TEXT + 1) + 1) + SLACK, dtype=np.uint8)  # (not zeroed: written before read)
    n = fn(None if head is None else head.ctypes.data, t.ctypes.data, rows, cols, buf.ctypes.data)
    return memoryview(buf)[:n]


def formatter() -> Callable[..., memoryview | bytes]:
    """`csv_lines` when its library builds and loads here, else the Python writer's."""
    if _library() is not None:
        return csv_lines
    from ..output.writers import csv_lines as python_lines
    return python_lines
