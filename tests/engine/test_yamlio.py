"""The YAML loader's reading of plain values (YAML 1.2 core schema, docs/format.md "Plain
values"): every accepted form with its value and type, every form YAML 1.1 reads differently
refused with a located message, and the warning for YAML 1.1 boolean words. Each case runs on
both parsers the loader uses (libyaml's, and PyYAML's pure-Python one, which reads every file
libyaml refuses), so the two can never type a value differently.
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from blockrun.engine.format import yamlcore, yamlio
from blockrun.engine.app.cli import main
from blockrun.engine.format.diagram import load, load_text
from blockrun.engine.base.errors import DiagramError
from blockrun.engine.format.yamlio import parse_yaml

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "diagrams").rglob("*.yaml"))
PARSERS = ["libyaml", "python"]


@pytest.fixture(params=PARSERS)
def parser(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Run the test with libyaml's parser (when PyYAML has it), then with the pure-Python one."""
    if request.param == "libyaml":
        if yamlio.FastCoreLoader is None:
            pytest.skip("PyYAML was built without libyaml")
    else:
        monkeypatch.setattr(yamlio, "FastCoreLoader", None)
    return request.param


ACCEPTED = [
    ("12", 12, int), ("-3", -3, int), ("+7", 7, int), ("0", 0, int), ("-0", 0, int),
    ("0x1A", 26, int), ("0xff", 255, int),
    ("0.5", 0.5, float), (".5", 0.5, float), ("-.5", -0.5, float), ("5.", 5.0, float),
    ("012.5", 12.5, float), ("1.0e-3", 1e-3, float), ("1e-3", 1e-3, float), ("1e3", 1000.0, float),
    ("2E6", 2e6, float), ("1.0e3", 1000.0, float), ("-.5E+3", -500.0, float), ("012e3", 12000.0, float),
    (".inf", math.inf, float), (".Inf", math.inf, float), ("+.INF", math.inf, float), ("-.inf", -math.inf, float),
    ("true", True, bool), ("True", True, bool), ("TRUE", True, bool),
    ("false", False, bool), ("False", False, bool), ("FALSE", False, bool),
    ("~", None, type(None)), ("null", None, type(None)), ("Null", None, type(None)), ("NULL", None, type(None)),
    ("", None, type(None)),
    # text in YAML 1.2 (several are numbers or booleans to YAML 1.1)
    ("1:30", "1:30", str), ("1:30.5", "1:30.5", str), ("=", "=", str), ("tRUE", "tRUE", str),
    ("yes", "yes", str), ("on", "on", str), ("Off", "Off", str), ("NO", "NO", str), ("y", "y", str),
    ("n", "n", str), ("inf", "inf", str), ("nan", "nan", str), ("+.nan", "+.nan", str), (".e3", ".e3", str),
    ("0x", "0x", str), ("0o", "0o", str), ("0b2", "0b2", str), ("1e", "1e", str), ("._", "._", str),
]


@pytest.mark.parametrize("text, value, kind", ACCEPTED, ids=[repr(a[0]) for a in ACCEPTED])
def test_accepted_plain_values_have_their_yaml_1_2_value_and_type(parser: str, text: str, value: object,
                                                                   kind: type) -> None:
    got = parse_yaml(f"a: {text}\n")["a"]
    assert type(got) is kind
    assert got == value


@pytest.mark.parametrize("text", [".nan", ".NaN", ".NAN"])
def test_nan_spellings_are_floats(parser: str, text: str) -> None:
    got = parse_yaml(f"a: {text}\n")["a"]
    assert type(got) is float and math.isnan(got)


REFUSED = [
    ("012", "012: a number with a leading zero is not accepted (YAML 1.1 reads it as 10, YAML 1.2 as 12)",
     "write 12"),
    ("-012", "(YAML 1.1 reads it as -10, YAML 1.2 as -12)", "write -12"),
    ("09", "(YAML 1.1 reads it as text, YAML 1.2 as 9)", "write 9"),
    ("00", "00: a number with a leading zero is not accepted (YAML 1.1 and 1.2 read it as 0)", "write 0"),
    ("0o12", "0o12: octal numbers are not accepted (YAML 1.1 reads it as text, YAML 1.2 as 10)",
     "write it in decimal (10)"),
    ("-0o12", "octal numbers are not accepted (YAML 1.1 and 1.2 read it as text)", "write it in decimal (-10)"),
    ("0b101", "0b101: binary numbers are not accepted (YAML 1.1 reads it as 5, YAML 1.2 as text)",
     "write it in decimal (5)"),
    ("1_000", "1_000: '_' between digits is YAML 1.1 only (YAML 1.1 reads it as 1000, YAML 1.2 as text)",
     "write 1000"),
    ("1_000.5", "(YAML 1.1 reads it as 1000.5, YAML 1.2 as text)", "write 1000.5"),
    (".5_0", "'_' between digits is YAML 1.1 only", "write .50"),
    ("0x_1A", "(YAML 1.1 reads it as 26, YAML 1.2 as text)", "write 0x1A"),
    ("-0x1A", "-0x1A: a sign before a hexadecimal number is YAML 1.1 only (YAML 1.1 reads it as -26, "
              "YAML 1.2 as text)", "write it in decimal (-26)"),
    ("2001-12-14", "2001-12-14 looks like a date: YAML 1.1 reads it as a timestamp, YAML 1.2 as text",
     "quote it ('2001-12-14')"),
    ("2001-12-14t21:59:43.10-05:00", "looks like a date", "quote it"),
    ("<<", "YAML merge keys ('<<') are not supported", "write the keys out"),
]


@pytest.mark.parametrize("text, message, hint", REFUSED, ids=[r[0] for r in REFUSED])
def test_forms_yaml_1_1_reads_differently_are_refused_where_they_are(parser: str, text: str, message: str,
                                                                      hint: str) -> None:
    with pytest.raises(DiagramError) as exc:
        parse_yaml(f"first: 1\nlist: [1, {text}]\n", "f.yaml")
    assert (exc.value.loc.file, exc.value.loc.line, exc.value.loc.col) == ("f.yaml", 2, 11)
    assert message in exc.value.message
    assert hint in exc.value.hint


def test_a_refused_form_is_refused_as_a_key_too(parser: str) -> None:
    with pytest.raises(DiagramError, match="leading zero") as exc:
        parse_yaml("record:\n  007: x\n", "f.yaml")
    assert (exc.value.loc.line, exc.value.loc.col) == (2, 3)


@pytest.mark.parametrize("text", ["'012'", '"0b101"', "'1_000'", "'2001-12-14'", "'<<'"])
def test_quoted_forms_are_text(parser: str, text: str) -> None:
    assert parse_yaml(f"a: {text}\n")["a"] == text[1:-1]


def test_refusing_a_huge_number_gives_a_short_message(parser: str) -> None:
    """More digits than Python converts (4,300) must still give a message, not a ValueError."""
    for text in ("0" + "7" * 5000, "1" * 5000 + "_1", "0o" + "7" * 5000, "-0x" + "f" * 5000, "1" * 5000,
                 "-" + "9" * 400):
        with pytest.raises(DiagramError) as exc:
            parse_yaml(f"a: {text}\n")
        assert len(exc.value.format()) < 400


def _warnings(text: str) -> list:
    found: list = []
    parse_yaml(text, "f.yaml", warnings=found)
    return found


def test_yaml_1_1_boolean_words_warn_as_keys_names_and_values(parser: str) -> None:
    found = _warnings("blocks:\n  on: {type: Gain, inputs: [off]}\n  x: {v: Yes, w: NO}\n")
    assert [(w.loc.line, w.loc.col) for w in found] == [(2, 3), (2, 29), (3, 10), (3, 18)]
    assert "'on' is read as the text 'on', but YAML 1.1 readers" in found[0].message
    assert "boolean true" in found[0].message and "boolean false" in found[1].message
    assert "quote it ('on')" in found[0].hint
    assert found[0].format().startswith("f.yaml:2:3: warning: ")


def test_quoted_words_y_n_and_other_cases_do_not_warn(parser: str) -> None:
    assert _warnings("a: ['on', \"yes\", y, n, Y, N, oN, yES, x]\n'off': 1\nb: |\n  on\n") == []


def test_an_aliased_word_warns_once_and_no_warnings_are_kept_when_the_file_fails(parser: str) -> None:
    assert len(_warnings("a: &w on\nb: *w\n")) == 1
    found: list = []
    with pytest.raises(DiagramError):
        parse_yaml("a: on\nb: 012\n", "f.yaml", warnings=found)
    assert found == []


def test_load_collects_warnings_of_subsystem_files_once(tmp_path: Path) -> None:
    (tmp_path / "sub.yaml").write_text("blockrun: 1\nblocks:\n  on: {type: Inport}\n"
                                       "  o: {type: Outport, inputs: [on]}\n")
    (tmp_path / "top.yaml").write_text(
        "blockrun: 1\nblocks:\n  c: {type: Constant, value: 1.0}\n"
        "  s1: {type: Subsystem, diagram: sub.yaml, inputs: [c]}\n"
        "  s2: {type: Subsystem, diagram: sub.yaml, inputs: [c]}\n")
    d = load(tmp_path / "top.yaml")
    assert [(Path(w.loc.file).name, w.loc.line, w.loc.col) for w in d.warnings] == \
        [("sub.yaml", 3, 3), ("sub.yaml", 4, 31)]
    assert load_text("blockrun: 1\nblocks:\n  yes: {type: Constant, value: 1.0}\n").warnings[0].loc.line == 3


def test_validate_and_run_print_the_warnings_located_and_still_succeed(tmp_path: Path,
                                                                       capfd: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "d.yaml"
    path.write_text("blockrun: 1\nsimulation: {t_end: 0.01, dt: 0.01}\nblocks:\n"
                    "  on: {type: Constant, value: 1.0}\nrecord: {x: on}\n")
    assert main(["validate", str(path)]) == 0
    out, err = capfd.readouterr()
    assert "ok (" in out
    lines = err.splitlines()
    assert lines[0].startswith(f"{path}:4:3: warning: 'on' is read as the text 'on'")
    assert lines[2].startswith(f"{path}:5:13: warning: ") and len(lines) == 4
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    assert f"{path}:4:3: warning: " in capfd.readouterr().err
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert "warning" not in capfd.readouterr().err


def _normalized_pyyaml(value: object) -> object:
    """PyYAML's (YAML 1.1) reading, with its one documented difference from blockrun undone: a
    float written without a dot or a signed exponent (1e-3) is text to YAML 1.1, a float to 1.2."""
    if isinstance(value, dict):
        return {k: _normalized_pyyaml(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_normalized_pyyaml(v) for v in value]
    if isinstance(value, str) and yamlcore.PLAIN_FLOAT.match(value):
        return float(value)
    return value


def _same(a: object, b: object) -> bool:
    """Equal values of equal types, all the way down (True == 1 is not enough; a LocDict is a dict)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [(type(k), k) for k in a] == [(type(k), k) for k in b] and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("path", SHIPPED, ids=[str(p.relative_to(ROOT)) for p in SHIPPED])
def test_every_shipped_file_means_the_same_to_yaml_1_1_readers(path: Path) -> None:
    """The shipped diagrams load to the values PyYAML's YAML 1.1 loader gives, so to the same
    values as before the YAML 1.2 resolvers (which differed from PyYAML only in the port 'on' of
    controller_compact.yaml, now renamed)."""
    text = path.read_text(encoding="utf-8")
    assert _same(parse_yaml(text, str(path)), _normalized_pyyaml(yaml.safe_load(text)))


@pytest.mark.parametrize("path", SHIPPED, ids=[str(p.relative_to(ROOT)) for p in SHIPPED])
def test_no_shipped_file_warns(path: Path) -> None:
    found: list = []
    parse_yaml(path.read_text(encoding="utf-8"), str(path), warnings=found)
    assert found == []


def test_a_plain_integer_beyond_any_float_is_refused_where_it_is_written(parser: str) -> None:
    """int() of 5,000 digits raised Python's ValueError (a traceback) from the loader."""
    with pytest.raises(DiagramError, match="has 5,000 digits: it is beyond any value") as exc:
        parse_yaml("a: 1\nb: [2, " + "1" * 5000 + "]\n", "f.yaml")
    assert (exc.value.loc.line, exc.value.loc.col) == (2, 8)
    assert parse_yaml("a: " + "9" * 300 + "\n")["a"] == int("9" * 300)   # 1e300 is a float: kept


@pytest.mark.parametrize("text", ["l: &r [1, *r]\n", "m: &m {a: 1, b: *m}\n", "m: &m {a: [1, {b: *m}]}\n"])
def test_an_alias_inside_the_collection_it_names_is_refused(parser: str, text: str) -> None:
    with pytest.raises(DiagramError, match="used inside the collection it names") as exc:
        parse_yaml(text, "f.yaml")
    assert exc.value.loc.line == 1


@pytest.mark.parametrize("flow", [True, False])
def test_nesting_past_the_parsers_own_depth_is_located(parser: str, flow: bool) -> None:
    """Past Python's recursion limit PyYAML's composer fails: the place is found from the events."""
    text = ("p: " + "[" * 1100 + "]" * 1100 + "\n") if flow else \
        "p:\n" + "".join("  " * (i + 1) + "-\n" for i in range(1200))
    with pytest.raises(DiagramError, match="nests deeper than 64 levels") as exc:
        parse_yaml(text, "f.yaml")
    assert exc.value.loc.line >= 1


# -- a big file libyaml refuses is not parsed a second time (#17 item 23) ----------------------------

def _big_file_with_an_error_at_its_end(chars: int) -> str:
    line = "  b{}: {{type: Constant, value: 1.0}}\n"
    body = "".join(line.format(i) for i in range(chars // len(line.format(0)) + 1))
    return "blockrun: 1\nname: big\nblocks:\n" + body + "  bad: [1, 2\n"


@pytest.mark.skipif(yamlio.FastCoreLoader is None, reason="PyYAML was built without libyaml: one parser only")
def test_a_big_file_libyaml_refuses_is_located_without_a_second_parse(monkeypatch) -> None:
    text = _big_file_with_an_error_at_its_end(yamlio.PYTHON_REPARSE_MAX + 1000)
    last = text.count("\n")

    def no_second_parse(*args: object) -> None:
        raise AssertionError("the pure-Python parser ran again on a big refused file")
    monkeypatch.setattr(yamlio, "CoreLoader", no_second_parse)
    with pytest.raises(DiagramError) as err:
        parse_yaml(text, "big.yaml")
    # the place the Python parser gives too: the end of the stream, after the unclosed list
    assert (err.value.loc.line, err.value.loc.col) == (last + 1, 1)
    assert err.value.message == "invalid YAML: did not find expected ',' or ']'"


def test_a_small_file_libyaml_refuses_keeps_the_documented_python_message() -> None:
    text = _big_file_with_an_error_at_its_end(2000)
    with pytest.raises(DiagramError) as err:
        parse_yaml(text, "small.yaml")
    assert err.value.message == "invalid YAML: expected ',' or ']', but got '<stream end>'"
    assert (err.value.loc.line, err.value.loc.col) == (text.count("\n") + 1, 1)
