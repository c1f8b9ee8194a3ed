"""Units typed into numbers (#16 item 3): the message says numbers are SI and what to write."""
import pytest

from blockrun.engine.base import expr


@pytest.mark.parametrize("text, hint", [
    ("1ms", "write 0.001 (1 ms in s)"),
    ("10 ms", "write 0.01 (10 ms in s)"),
    ("1e-3s", "write 0.001 (1e-3 s in s)"),
    ("5 µs", "write 5e-06 (5 µs in s)"),
    ("2.5 km", "write 2500 (2.5 km in m)"),
    ("500 g", "write 0.5 (500 g in kg)"),
    ("12 %", "write 0.12 (12 % as a fraction)"),
    ("0.5 kg", "write 0.5"),
    ("30 deg", "write deg(30): deg() converts to radians"),
    ("30°", "write deg(30)"),
    ("100 rpm", "write rpm(100): rpm() converts to rad/s"),
])
def test_a_number_with_a_unit_says_numbers_are_si_and_what_to_write(text, hint):
    with pytest.raises(expr.ExprError) as err:
        expr.parse(text)
    assert str(err.value).startswith(f"'{text}' is a number with a unit: numbers in blockrun are SI values")
    assert err.value.hint.startswith(hint)


def test_a_number_before_a_name_suggests_multiplying():
    with pytest.raises(expr.ExprError) as err:
        expr.parse("2pi")
    assert "number followed by the name 'pi'" in str(err.value)
    assert "2*pi" in err.value.hint


@pytest.mark.parametrize("text", ["1e5", "2.5e-3", "-.5", "3*x", "deg(30)", "2 * pi"])
def test_valid_numbers_and_expressions_are_not_mistaken_for_units(text):
    assert expr.parse(text).source == text


def test_a_keyword_after_a_number_keeps_the_syntax_message():
    with pytest.raises(expr.ExprError) as err:
        expr.parse("5 and")
    assert "invalid expression" in str(err.value)
