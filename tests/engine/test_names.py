"""The one rule for names (engine/base/names.py): what it admits is safe wherever a name is written
(generated code, CSV headers, DOT and Mermaid, file names, messages), and nothing a run
writes leaves its output folder."""
from __future__ import annotations

import json
import keyword
import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from blockrun.engine import compile, load_text
from blockrun.engine.base import names
from blockrun.engine.model.block import Port
from blockrun.engine.app.cli import main
from blockrun.engine.plan.codegen import generate
from blockrun.engine.format.diagram import load
from blockrun.engine.format.plots import PlotSpec
from blockrun.engine.base.errors import DiagramError, Location, SimulationFault, printable
from blockrun.engine.base.expr import CONSTANTS, FUNCTIONS
from blockrun.engine.backends.fused import FusedSimulation
from blockrun.engine.output.dot import to_dot
from blockrun.engine.output.graph import build_graph
from blockrun.engine.output.mermaid import to_mermaid
from blockrun.engine.output.plotting import read_signals
from blockrun.engine.output.writers import write_csv
from blockrun.engine.app.runner import ONE_BY_ONE_MAX
from blockrun.engine.format.schema import diagram_schema

PROPERTY = settings(max_examples=25, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

#: characters a hostile diagram would try: separators, quotes, CSV and formula characters,
#: control and bidi characters, look-alikes, space variants
NASTY = "/\\\0\n\r\t\x1b\x7f ,;\"'[]=+@-.:*?<>|\u202e\u2066\u200b\u200e\ufeff\u00a0\u2028θéＫﬁ"
ANY_TEXT = st.text(alphabet=st.sampled_from(sorted(names.NAME_CHARS) + list(NASTY)), max_size=12)


# -- the rule ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind, text", [
    (names.IDENTIFIER, "x"), (names.IDENTIFIER, "_hidden"), (names.IDENTIFIER, "k1_z"),
    (names.COLUMN, "x"), (names.COLUMN, "ctrl.u"), (names.COLUMN, "3d-pos"), (names.COLUMN, "aux"),
    (names.FILE_NAME, "quad_fl"), (names.FILE_NAME, "v1.2-final"), (names.FILE_NAME, "2024_run"),
    (names.FILE_NAME, "console"), (names.FILE_NAME, "x" * names.MAX_FILE_NAME_CHARS),
])
def test_the_rule_admits(kind, text):
    assert names.problem(kind, text) is None


@pytest.mark.parametrize("kind, text, why", [
    (names.IDENTIFIER, "a.b", "'.' is not allowed"), (names.IDENTIFIER, "1x", "starts with '1'"),
    (names.IDENTIFIER, "c\n", "'\\n' is not allowed"), (names.IDENTIFIER, "\u202eabc", "'\\u202e'"),
    (names.IDENTIFIER, "θ", "'θ' is not allowed"), (names.IDENTIFIER, "", "empty"),
    (names.COLUMN, "x\ry", "'\\r'"), (names.COLUMN, "=1+1", "'='"), (names.COLUMN, "+x", "'+'"),
    (names.COLUMN, "-x", "starts with '-'"), (names.COLUMN, "@x", "'@'"), (names.COLUMN, "a,b", "','"),
    (names.COLUMN, ".x", "starts with '.'"), (names.COLUMN, "x y", "' '"),
    (names.FILE_NAME, "..", "starts with '.'"), (names.FILE_NAME, ".", "starts with '.'"),
    (names.FILE_NAME, "a/b", "'/'"), (names.FILE_NAME, "a\\b", "'\\\\'"), (names.FILE_NAME, "a\0", "'\\x00'"),
    (names.FILE_NAME, "-rf", "starts with '-'"), (names.FILE_NAME, "x.", "ends with '.'"),
    (names.FILE_NAME, "NUL", "device name"), (names.FILE_NAME, "com1.txt", "device name"),
    (names.FILE_NAME, "x" * (names.MAX_FILE_NAME_CHARS + 1), "longer than"),
    (names.FILE_NAME, 3, "not a string"),
])
def test_the_rule_refuses(kind, text, why):
    trouble = names.problem(kind, text)
    assert trouble is not None and why in trouble


def test_every_admitted_name_is_also_admitted_by_the_wider_kinds():
    """identifier < column: a record column named after a reference 'sub.block' is a column."""
    for text in ("x", "_x", "a1", "ctrl.u.out"):
        assert names.is_valid(names.COLUMN, text)


@PROPERTY
@given(kind=st.sampled_from(names.KINDS), text=ANY_TEXT)
def test_the_safe_spelling_is_always_valid(kind, text):
    assert names.is_valid(kind, names.safe_spelling(kind, text))


@PROPERTY
@given(kind=st.sampled_from(names.KINDS), text=ANY_TEXT)
@example(kind=names.FILE_NAME, text="CoM1.x")
@example(kind=names.FILE_NAME, text="console")
@example(kind=names.FILE_NAME, text="nul\n")
@example(kind=names.FILE_NAME, text="a.")
@example(kind=names.FILE_NAME, text="x" * names.MAX_FILE_NAME_CHARS)
@example(kind=names.FILE_NAME, text="x" * (names.MAX_FILE_NAME_CHARS + 1))
@example(kind=names.IDENTIFIER, text="x\n")
def test_the_schema_says_what_the_loader_says(kind, text):
    """The JSON Schema's patterns are generated from the same rule (matched here as JSON
    Schema does, over the whole string: Python's '$' would also match before a final '\\n')."""
    pattern = names.schema_pattern(kind)
    whole = re.search(pattern, text) is not None and not text.endswith("\n")
    assert whole == (names.explain(kind, text) is None), (kind, text, pattern)
    assert whole == names.is_valid(kind, text)


def test_the_schema_uses_the_rule():
    schema = json.dumps(diagram_schema())
    for kind in names.KINDS:
        assert json.dumps(names.schema_pattern(kind)) in schema


def test_a_block_class_cannot_declare_a_port_the_rule_refuses():
    with pytest.raises(TypeError, match="port name"):
        Port("in 1")
    with pytest.raises(TypeError, match="port name"):
        Port("out\n")


# -- messages never print invisible characters ----------------------------------------------------------


def test_messages_escape_control_and_bidi_characters():
    text = DiagramError("unknown block type 'x\x1b[2J\u202e'", Location("a\nb.yaml", 3, 4),
                        path="p\u2066", hint="did you mean '\u200bGain'?").format()
    lines = text.split("\n")
    assert len(lines) == 2 and lines[1].startswith("  hint: ")
    assert all(c.isprintable() for line in lines for c in line)
    assert "x\\x1b[2J\\u202e" in text and "a\\nb.yaml:3:4" in text and "\\u200bGain" in text
    fault = SimulationFault("NaN in\r output", block="b\x00", port="out", t=1.0, step=3).format()
    assert fault.isprintable() and "\\r" in fault and "b\\x00" in fault
    assert printable("plain é ünïcode stays") == "plain é ünïcode stays"


def test_the_cli_escapes_a_terminal_escape_sequence_from_a_diagram(tmp_path, capfd):
    path = tmp_path / "esc.yaml"
    path.write_text('blockrun: 1\nblocks:\n  c: {type: "Gain\\e]0;owned\\a\\e[2J"}\n', encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    out, err = capfd.readouterr()
    assert "\x1b" not in err and "\x07" not in err and "\\x1b]0;owned\\x07\\x1b[2J" in err
    assert len(err.rstrip("\n").split("\n")) <= 2


# -- whatever the rule admits is safe where names are written -----------------------------------------

IDENT = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,10}", fullmatch=True)
COLUMN = st.from_regex(r"[A-Za-z0-9_][A-Za-z0-9_.\-]{0,10}", fullmatch=True).filter(lambda c: c != "time")
FILE = st.from_regex(r"[A-Za-z0-9_][A-Za-z0-9_.\-]{0,10}", fullmatch=True).filter(
    lambda n: names.is_valid(names.FILE_NAME, n))
#: Expression ports are names of the expression language: not a keyword, function or constant
PORT = IDENT.filter(lambda n: not keyword.iskeyword(n) and not n.startswith("_") and n not in FUNCTIONS
                    and n not in CONSTANTS and n not in ("True", "False"))


@settings(PROPERTY, max_examples=15)
@given(blocks=st.lists(IDENT, min_size=4, max_size=4, unique=True), param=IDENT.filter(lambda n: n[0] != "_"),
       ports=st.lists(PORT, min_size=2, max_size=2, unique=True),
       columns=st.lists(COLUMN, min_size=2, max_size=2, unique=True), name=FILE)
@example(blocks=["def", "None", "np", "X"], param="s0_0", ports=["XD", "HOST"], columns=["1e5", "true"],
         name="1.0")
@example(blocks=["step", "_c0", "record_now", "observe"], param="lambda_", ports=["t", "k"],
         columns=["0", "a.b-c"], name="null")
def test_every_allowed_name_is_safe_in_code_csv_dot_and_mermaid(blocks, param, ports, columns, name):
    if param in ports:
        ports = [p + "_in" for p in ports]
    b0, b1, b2, b3 = blocks
    q = json.dumps  # a JSON string is a YAML double-quoted string: names stay strings
    text = f"""blockrun: 1
name: {q(name)}
simulation: {{t_end: 0.005, dt: 0.001, solver: rk4}}
params: {{{q(param)}: 2.0}}
blocks:
  {q(b0)}: {{type: Constant, value: {q(param)}}}
  {q(b1)}: {{type: Gain, gain: 3.0, inputs: {{in: {q(b0)}}}}}
  {q(b2)}: {{type: Integrator, inputs: [{q(b1)}]}}
  {q(b3)}: {{type: Expression, expression: {q(f"{ports[0]} * 2 + {ports[1]}")},
            inputs: {{{q(ports[0])}: {q(b2 + ".out")}, {q(ports[1])}: {q(b0)}}}}}
record: {{{q(columns[0])}: {q(b2)}, {q(columns[1])}: {q(b3)}}}
"""
    d = load_text(text)
    assert d.name == name and list(d.blocks) == blocks
    plan = compile(d)
    for batch in (False, True):  # generate() compiles and execs the code; so does compile() here
        builtins_compile(generate(plan, batch=batch).source)
    rec = FusedSimulation(plan).run()
    assert rec[columns[0]][-1] == pytest.approx(6.0 * 0.005)   # integral of 3 * 2
    # CSV: the header reads back as the columns, one field each
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"blockrun-names-{os.getpid()}.csv"
    try:
        write_csv(rec, path)
        back = read_signals(path)
    finally:
        path.unlink(missing_ok=True)
    assert list(back.columns) == columns
    assert np.array_equal(back.columns[columns[1]], rec[columns[1]])
    # DOT and Mermaid: one line per node and per wire, every name quoted or escaped
    g = build_graph(d)
    header_lines = 4
    assert len(to_dot(g).splitlines()) == header_lines + len(g.nodes) + len(g.wires) + 1
    assert len(to_mermaid(g).splitlines()) == 1 + len(g.nodes) + len(g.wires)


def builtins_compile(source: str) -> None:
    import builtins
    builtins.compile(source, "<generated>", "exec")


# -- nothing a run writes leaves its folder ---------------------------------------------------------------


def _files(root: Path) -> set[Path]:
    return {p.relative_to(root) for p in root.rglob("*")}


DIAGRAM = """blockrun: 1
name: {name}
simulation: {{t_end: 0.01, dt: 0.001}}
params: {{k: 1.0}}
blocks:
  c: {{type: Constant, value: k}}
  x: {{type: Integrator, inputs: [c]}}
record: {{x: x}}
plots:
  position:
    panels: [{{signals: [x], unit: m}}]
"""


def test_a_run_writes_only_inside_its_output_folder(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    work = tmp_path / "work"
    work.mkdir()
    (work / "flight.yaml").write_text(DIAGRAM.format(name="flight"))
    monkeypatch.chdir(work)
    before = _files(work)
    # the default folder out/<name>/, a sweep one by one (instances/NNN/), a batch, and --plot
    assert main(["run", "flight.yaml", "--quiet", "--plot"]) == 0
    assert main(["run", "flight.yaml", "--quiet", "--out", "sweep", "--sweep", "k=1,2", "--plot"]) == 0
    batch = [str(v) for v in range(ONE_BY_ONE_MAX + 1)]
    assert main(["run", "flight.yaml", "--quiet", "--out", "batch", "--sweep", "k=" + ",".join(batch)]) == 0
    new = _files(work) - before
    assert new and all(p.parts[0] in ("out", "sweep", "batch") for p in new), sorted(new)
    assert {p.parts[1] for p in new if p.parts[0] == "out" and len(p.parts) > 1} == {"flight"}
    instances = {p.parts[2] for p in new if p.parts[0] in ("sweep", "batch") and len(p.parts) > 2
                 and p.parts[1] == "instances"}
    assert instances == {f"{i:03d}" for i in range(len(batch))}   # instance folders are numbered, never named
    assert not any(p.name.startswith(".") for p in new)    # no temporary file left behind


@pytest.mark.parametrize("name", ['".."', '"."', '"../x"', '"/tmp/x"', '"x/.."', '"x\\\\.."', '"\\0"'])
def test_a_diagram_name_never_makes_a_folder_outside_out(tmp_path, monkeypatch, capfd, name):
    work = tmp_path / "work"
    work.mkdir()
    (work / "d.yaml").write_text(DIAGRAM.format(name=name))
    monkeypatch.chdir(work)
    before = _files(tmp_path)
    assert main(["run", "d.yaml", "--quiet"]) == 2
    assert _files(tmp_path) == before
    err = capfd.readouterr().err
    assert err.startswith("d.yaml:2:7: error: diagram name ") and "\n  hint: " in err


def test_a_file_stem_that_is_not_a_safe_name_is_made_safe(tmp_path):
    path = tmp_path / "my flight (v2).yaml"
    path.write_text(DIAGRAM.format(name="x").replace("name: x\n", ""))
    assert load(path).name == "my_flight__v2"
    con = tmp_path / "con.yaml"
    con.write_text(DIAGRAM.format(name="x").replace("name: x\n", ""))
    assert load(con).name == "con_"


def test_the_write_guard_refuses_what_the_loader_would_have_refused(tmp_path):
    for bad in ("..", ".", "", "a/b", "../x", "a\\b", "x\0"):
        with pytest.raises(DiagramError, match="refusing to write"):
            names.path_inside(tmp_path, bad)
    assert names.path_inside(tmp_path, "fine.png") == tmp_path / "fine.png"


def test_the_write_guard_refuses_a_symlink_out_of_the_folder(tmp_path):
    outside = tmp_path / "precious.png"
    outside.write_bytes(b"keep me")
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "position.png").symlink_to(outside)
    with pytest.raises(DiagramError, match="refusing to write a figure"):
        names.path_inside(folder, "position.png", "a figure")
    (folder / "inside.png").symlink_to(folder / "other.png")   # a link within the folder is fine
    assert names.path_inside(folder, "inside.png") == folder / "inside.png"


def test_figures_are_written_through_the_guard(tmp_path):
    """plotting.save checks each figure's path even for a plot spec that did not come from the loader."""
    pytest.importorskip("matplotlib")
    from blockrun.engine.output.plotting import Signals, plot_run
    signals = Signals(np.array([0.0, 1.0]), {"x": np.array([0.0, 1.0])})
    folder = tmp_path / "run"
    spec = PlotSpec(name="../escaped", kind="time", title="", loc=Location())
    spec.panels = load_text(DIAGRAM.format(name="x")).plots["position"].panels
    with pytest.raises(DiagramError, match="refusing to write a figure"):
        plot_run({"../escaped": spec}, signals, folder)
    assert not (tmp_path / "escaped.png").exists()
