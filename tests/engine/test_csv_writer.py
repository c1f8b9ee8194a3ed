"""signals.csv's numbers (engine/output/writers.py): every double reads back exactly, written
as Python's shortest repr, by the whole-file and the streamed writer alike."""
from __future__ import annotations

import math

import numpy as np

from blockrun.engine.output.writers import CsvStream, csv_lines

TRICKY = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 2.225073858507201e-308, 1e308,
          1.7976931348623157e308, -1.7976931348623157e308, math.nan, math.inf, -math.inf, 0.1, 1 / 3,
          2.0 ** 53 + 2, 1e16, 1e-5, 123456789.123456789, -7.105427357601002e-22, 248.41444713363205]


def read_back(text: str) -> list[list[float]]:
    return [[float(v) for v in line.split(",")] for line in text.splitlines()]


def same_doubles(a: list[float], b: list[float]) -> bool:
    """Bit for bit, NaN as NaN (its sign and payload are not kept, as with repr)."""
    return all((math.isnan(x) and math.isnan(y)) or np.float64(x).tobytes() == np.float64(y).tobytes()
               for x, y in zip(a, b, strict=True))


def test_tricky_values_round_trip_exactly():
    table = np.array([TRICKY, TRICKY[::-1]])
    back = read_back(csv_lines(table))
    assert same_doubles(back[0], TRICKY) and same_doubles(back[1], TRICKY[::-1])


def test_random_doubles_of_every_magnitude_round_trip_exactly():
    rng = np.random.default_rng(14)
    bits = rng.integers(0, 2 ** 63, size=(500, 8), dtype=np.int64).view(np.float64)  # any double
    bits = np.where(np.isfinite(bits), bits, 0.0)
    back = np.array(read_back(csv_lines(bits)))
    assert back.tobytes() == bits.tobytes()


def test_each_number_is_its_repr_separated_by_commas():
    table = np.array([[0.5, -0.0, 1e-05], [math.nan, math.inf, 3.0]])
    assert csv_lines(table) == "0.5,-0.0,1e-05\nnan,inf,3.0\n"
    assert csv_lines(table) == "".join(",".join(repr(float(v)) for v in row) + "\n" for row in table)


def test_booleans_and_integers_are_written_as_floats_and_no_rows_as_nothing():
    assert csv_lines(np.array([[True, False]])) == "1.0,0.0\n"
    assert csv_lines(np.array([[2, -3]])) == "2.0,-3.0\n"
    assert csv_lines(np.zeros((0, 4))) == ""


def test_the_stream_writes_time_then_the_columns(tmp_path):
    path = tmp_path / "signals.csv"
    stream = CsvStream(path, ["time", "a", "b"])
    stream.write(np.array([0.0, 0.001]), np.array([[TRICKY[2], TRICKY[3]], [TRICKY[6], TRICKY[9]]]))
    stream.write(np.array([0.002]), np.array([[True, 7]]))
    stream.close()
    lines = path.read_text().splitlines()
    assert lines[0] == "time,a,b"
    back = read_back("\n".join(lines[1:]))
    assert same_doubles(back[0], [0.0, 5e-324, -5e-324])
    assert same_doubles(back[1], [0.001, 1e308, math.nan])
    assert back[2] == [0.002, 1.0, 7.0]
