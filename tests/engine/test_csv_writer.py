"""signals.csv's numbers: every double reads back exactly, written as Python's shortest repr,
by the Python writer (engine/output/writers.py) and the C one (engine/backends/csvtext.py),
whole-file and streamed alike; the C text is compared with repr on millions of doubles."""
from __future__ import annotations

import math

import numpy as np
import pytest

from blockrun.engine.backends import csvtext
from blockrun.engine.output import writers
from blockrun.engine.output.writers import CsvStream

TRICKY = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 2.225073858507201e-308, 1e308,
          1.7976931348623157e308, -1.7976931348623157e308, math.nan, math.inf, -math.inf, 0.1, 1 / 3,
          2.0 ** 53 + 2, 1e16, 1e-5, 123456789.123456789, -7.105427357601002e-22, 248.41444713363205]


@pytest.fixture(params=["python", "c"])
def writer(request):
    """Each writer as it is (bytes-like ASCII); the C one must build here (CI installs a compiler)."""
    if request.param == "python":
        return writers.csv_lines
    assert csvtext.formatter() is csvtext.csv_lines, "the C formatter did not build"
    return csvtext.csv_lines


@pytest.fixture
def csv_lines(writer):
    """Each writer's lines as a str."""
    return lambda table, first=None: text(writer(table, first))


def text(lines) -> str:
    assert isinstance(lines, (bytes, memoryview))
    return bytes(lines).decode("ascii")


def read_back(text: str) -> list[list[float]]:
    return [[float(v) for v in line.split(",")] for line in text.splitlines()]


def same_doubles(a: list[float], b: list[float]) -> bool:
    """Bit for bit, NaN as NaN (its sign and payload are not kept, as with repr)."""
    return all((math.isnan(x) and math.isnan(y)) or np.float64(x).tobytes() == np.float64(y).tobytes()
               for x, y in zip(a, b, strict=True))


def test_tricky_values_round_trip_exactly(csv_lines):
    table = np.array([TRICKY, TRICKY[::-1]])
    back = read_back(csv_lines(table))
    assert same_doubles(back[0], TRICKY) and same_doubles(back[1], TRICKY[::-1])


def test_random_doubles_of_every_magnitude_round_trip_exactly(csv_lines):
    rng = np.random.default_rng(14)
    bits = rng.integers(0, 2 ** 63, size=(500, 8), dtype=np.int64).view(np.float64)  # any double
    bits = np.where(np.isfinite(bits), bits, 0.0)
    back = np.array(read_back(csv_lines(bits)))
    assert back.tobytes() == bits.tobytes()


def test_each_number_is_its_repr_separated_by_commas(csv_lines):
    table = np.array([[0.5, -0.0, 1e-05], [math.nan, math.inf, 3.0]])
    assert csv_lines(table) == "0.5,-0.0,1e-05\nnan,inf,3.0\n"
    assert csv_lines(table) == "".join(",".join(repr(float(v)) for v in row) + "\n" for row in table)


def test_booleans_and_integers_are_written_as_floats_and_no_rows_as_nothing(csv_lines):
    assert csv_lines(np.array([[True, False]])) == "1.0,0.0\n"
    assert csv_lines(np.array([[2, -3]])) == "2.0,-3.0\n"
    assert csv_lines(np.zeros((0, 4))) == ""


def test_a_first_column_is_written_before_each_row(csv_lines):
    table = np.array([[0.5, -0.0], [1e-05, math.nan]])
    assert csv_lines(table, np.array([0.0, 0.001])) == "0.0,0.5,-0.0\n0.001,1e-05,nan\n"
    assert csv_lines(np.zeros((2, 0)), np.array([1.0, 2.5])) == "1.0\n2.5\n"
    assert csv_lines(np.zeros((0, 3)), np.zeros(0)) == ""


def test_the_stream_writes_time_then_the_columns(tmp_path, writer):
    path = tmp_path / "signals.csv"
    stream = CsvStream(path, ["time", "a", "b"], writer)
    stream.write(np.array([0.0, 0.001]), np.array([[TRICKY[2], TRICKY[3]], [TRICKY[6], TRICKY[9]]]))
    stream.write(np.array([0.002]), np.array([[True, 7]]))
    stream.close()
    lines = path.read_text().splitlines()
    assert lines[0] == "time,a,b"
    back = read_back("\n".join(lines[1:]))
    assert same_doubles(back[0], [0.0, 5e-324, -5e-324])
    assert same_doubles(back[1], [0.001, 1e308, math.nan])
    assert back[2] == [0.002, 1.0, 7.0]


def _reprs(values) -> str:
    return "".join(repr(float(v)) + "\n" for v in values)


def _hard_cases() -> list[float]:
    """Doubles where shortest-digit algorithms go wrong: powers of two and their neighbours (the
    interval is lopsided), subnormals, integers and decimal-looking values near the notation
    switch, and multiples of high powers of five (the exact-quotient cases)."""
    out = [2.0 ** e for e in range(-1074, 1024)]
    out += [float(np.nextafter(2.0 ** e, 0)) for e in range(-1073, 1024)]
    out += [float(np.nextafter(2.0 ** e, math.inf)) for e in range(-1074, 1023)]
    out += [float(k * 10 ** j) for k in range(1, 120) for j in range(0, 24)]
    out += [float(f"{m}e{x}") for m in (1, 12, 123456789, 1234567890123456, 12345678901234567, 99999999999999999)
            for x in range(-340, 300, 3)]
    out += [k * 5.0 ** j * 2.0 ** e for k in (1, 3, 7, 9, 13) for j in range(18, 24) for e in range(0, 900, 11)]
    out += [1e-4, 1e-5, 9.999999999999999e-5, 1e16, 9999999999999998.0, 1234567890123456.0, 12345678901234567.0]
    return [v for v in out if math.isfinite(v)]


def test_the_c_writer_is_repr_on_the_hard_cases_and_a_million_random_doubles():
    assert csvtext.formatter() is csvtext.csv_lines
    hard = np.array(_hard_cases())
    assert text(csvtext.csv_lines(hard[:, None])) == _reprs(hard)
    rng = np.random.default_rng(2024)
    bits = rng.integers(0, 2 ** 64 - 1, size=(125_000, 8), dtype=np.uint64, endpoint=True).view(np.float64)
    assert bytes(csvtext.csv_lines(bits)) == writers.csv_lines(bits)  # (NaN payloads and signs: 'nan', as repr)
    walk = np.cumsum(rng.normal(size=(5000, 22)), axis=0) * 0.37  # a run's signals
    assert bytes(csvtext.csv_lines(walk)) == writers.csv_lines(walk)
    assert bytes(csvtext.csv_lines(walk[:, 1:], walk[:, 0])) == writers.csv_lines(walk)


def test_without_a_compiler_the_python_writer_is_used(monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-here")
    csvtext._library.cache_clear()
    try:
        assert csvtext.formatter() is writers.csv_lines
        assert csvtext.csv_lines(np.array([[0.1, -0.0]])) == b"0.1,-0.0\n"
    finally:
        csvtext._library.cache_clear()
