"""Values written as YAML text read back as the same value with blockrun's YAML 1.2 loader."""
from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blockrun.engine.app.edit.yamltext import _same, flow_text, same_value, scalar_text
from blockrun.engine.format.yamlio import parse_yaml

TRICKY = ["yes", "No", "ON", "null", "~", "", "1", "-1", "1.0", "0x10", "012", "1_000", "1:30", "2001-12-14",
          ".inf", "-.inf", ".nan", "1e3", "true", "False", "a: b", "a:b", "#x", "x #y", "-", "- a", "[a]", "{a}",
          "*a", "&a", "!a", "%a", "@a", "`a", "'a", '"a', "a,b", " a", "a ", "é€😀", "<<", "?", "? a", "|", ">",
          "a\nb", "tab\there", "\x85", "\u2028", "\x7f", "\ufeff", "back\\slash", "y", "n", "+-",
          "2 * zeta * w", "-w**2", "deg(30)"]


def _read(text: str):
    return parse_yaml("{k: " + text + "}")["k"], parse_yaml("k: " + text + "\n")["k"]


@pytest.mark.parametrize("value", TRICKY)
def test_a_string_reads_back_as_itself(value):
    text = scalar_text(value)
    assert _read(text) == (value, value)
    assert scalar_text(value, "'") == text or _read(scalar_text(value, "'")) == (value, value)


def test_plain_where_plain_reads_back_and_quoted_otherwise():
    assert [scalar_text(v) for v in ("+-", "2 * zeta * w", "-w**2", "deg(30)", "é€")] == \
        ["+-", "2 * zeta * w", "-w**2", "deg(30)", "é€"]
    assert [scalar_text(v) for v in ("yes", "null", "1.0", "012", "a: b", "")] == \
        ['"yes"', '"null"', '"1.0"', '"012"', '"a: b"', '""']
    assert scalar_text("it's", "'") == "'it''s'"


@settings(max_examples=300, deadline=None)
@given(st.recursive(st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=False)
                    | st.text(max_size=12) | st.sampled_from(TRICKY),
                    lambda inner: st.lists(inner, max_size=4), max_leaves=8))
def test_any_value_reads_back(value):
    text = flow_text(value)
    flow, block = _read(text)
    assert _same(flow, value) and _same(block, value)


def test_same_value_compares_values_not_spellings():
    assert same_value("1.9851e-4", "0.00019851") and same_value('"+-"', "+-") and same_value("[1, 2]", "[1,2]")
    assert not same_value("2", "2.0") and not same_value("true", "1") and not same_value("a", "b")


def test_an_aligned_comment_keeps_its_column():
    from blockrun.engine.app.edit.yamltext import splice_aligned
    line = "  a3: {inputs: [p_z, d_z]}      # eq. (16)\n"
    at = line.index("p_z")
    assert splice_aligned(line, at, at + 3, "p_alt") == "  a3: {inputs: [p_alt, d_z]}    # eq. (16)\n"
    assert splice_aligned(line, at, at + 3, "p") == "  a3: {inputs: [p, d_z]}        # eq. (16)\n"
    assert splice_aligned(line, at, at + 3, "a_much_longer_name") == \
        "  a3: {inputs: [a_much_longer_name, d_z]}  # eq. (16)\n"  # at least two spaces stay
    quoted = '  a: {x: p_z, s: "a  #b"}\n'
    at = quoted.index("p_z")
    assert splice_aligned(quoted, at, at + 3, "q") == '  a: {x: q, s: "a  #b"}\n'  # '#' in quotes: not a comment
