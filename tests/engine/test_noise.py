"""The counter-based noise (engine/model/noise.py): known splitmix64 values, its log and cos
against the C library's, and the generated scalar function equal to the numpy definition."""
from __future__ import annotations

import math

import numpy as np
import pytest

from blockrun.engine import ops
from blockrun.engine.model.noise import _cos_of_turn, _log_of_count, gaussian, normal_of_counters, splitmix64
from blockrun.engine.model.trace import TraceError, refs
from blockrun.engine.plan.tracegen import gaussian_source


def test_splitmix64_gives_the_reference_stream():
    # SplitMix64 seeded with 0: its state moves by the golden gamma, outputs e220a8397b1dcdaf, 6e789e6aa1b965f4
    assert int(splitmix64(np.uint64(0))) == 0xE220A8397B1DCDAF
    assert int(splitmix64(np.uint64(0x9E3779B97F4A7C15))) == 0x6E789E6AA1B965F4


def test_log_of_a_count_is_within_3_ulps_of_the_c_library():
    counts = np.r_[1.0, 2.0, 3.0, 2.0 ** 52, 2.0 ** 53 - 1.0, 2.0 ** 53,
                   np.random.default_rng(0).integers(1, 2 ** 53, 20_000).astype(float)]
    ours = _log_of_count(counts)
    ref = np.array([math.log(v * 2.0 ** -53) for v in counts])         # the scaling is exact
    assert ours[-14_000] != 0.0 and ours[5] == 0.0                 # ln(2^53 2^-53) = 0 exactly
    assert np.all(np.abs(ours - ref) <= 3 * np.spacing(np.abs(ref)) + 1e-300)
    assert ours[0] == pytest.approx(-53.0 * math.log(2.0), rel=1e-15)    # the smallest u1 = 2^-53


def test_cos_of_a_turn_takes_the_quadrant_exactly():
    bits = np.array([0, 1 << 62, 2 << 62, 3 << 62, (1 << 61) | (1 << 11)], dtype=np.uint64)
    c = _cos_of_turn(bits)
    assert list(c[:4]) == [1.0, -0.0, -1.0, 0.0]                  # u = 0, 1/4, 1/2, 3/4 exactly
    u = float(((1 << 61) | (1 << 11)) >> 11) * 2.0 ** -53          # 1/8 + 2^-53
    assert c[4] == pytest.approx(math.cos(2 * math.pi * u), abs=2e-16)
    rnd = np.random.default_rng(1).integers(0, 2 ** 63, 20_000, dtype=np.uint64) * np.uint64(2)
    turns = (rnd >> np.uint64(11)).astype(float) * 2.0 ** -53
    assert np.max(np.abs(_cos_of_turn(rnd) - np.cos(2 * np.pi * turns))) < 1e-15


def test_gaussian_is_pure_broadcasts_and_is_standard_normal():
    z = ops.gaussian(np.arange(4000)[:, None], 7, np.arange(5))
    assert z.shape == (4000, 5)
    assert abs(z.mean()) < 0.03 and abs(z.std() - 1.0) < 0.03
    np.testing.assert_array_equal(z[17], gaussian(17, 7, np.arange(5)))
    assert gaussian(3, 2, 1) == normal_of_counters(np.uint64(3), np.uint64(2), np.uint64(1))


def test_the_generated_scalar_function_is_the_numpy_definition_bit_for_bit():
    namespace = {"math": math, "np": np}
    exec(compile(gaussian_source(False), "<test>", "exec"), namespace)
    scalar = namespace["_gaussian"]
    rng = np.random.default_rng(2)
    seeds, samples = rng.integers(0, 2 ** 53, 300), rng.integers(0, 2 ** 40, 300)
    for s, j in zip(seeds, samples):
        for e in range(3):
            assert scalar(int(s), int(j), e) == gaussian(s, j, e)
    numba_text = gaussian_source(True)
    assert numba_text.startswith('@_njit("float64(uint64, uint64, uint64)")')
    assert "np.uint64(11400714819323198485)" in numba_text and "& 18446744073709551615" not in numba_text


def test_round_of_the_time_is_traced_and_of_a_signal_refused():
    t = refs(["t"], (), np.float64, 1, batched=False)
    k = round(t / 0.25)
    assert k.cells[()].op == "round" and k.cells[()].dtype == np.int64
    with pytest.raises(TraceError, match="np.rint"):
        round(refs(["u"], (), np.float64, 1))
