"""The ``blockrun`` command line: run, validate, blocks, schema; files written; exit codes.

Most tests call `blockrun.engine.app.cli.main` in-process (tmp_path for outputs, capsys for
the streams); a few run the real console script to check exit codes of a process.
"""
from __future__ import annotations

import inspect
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import Simulation, compile, load
from blockrun.engine.model import registry
from blockrun.engine.app.cli import main

ROOT = Path(__file__).resolve().parents[2]
MASS = ROOT / "diagrams" / "mass_spring.yaml"
CONSOLE_SCRIPT = Path(sys.executable).parent / "blockrun"


def read_csv(path: Path) -> tuple[list[str], list[list[float]]]:
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [[float(v) for v in line.split(",")] for line in lines[1:]]
    return header, rows


def damped(t: np.ndarray, w: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """x'' + 2 zeta w x' + w^2 x = 0 with x(0) = 1, v(0) = 0 (underdamped): x and v = x'."""
    wd = w * math.sqrt(1.0 - zeta**2)
    decay = np.exp(-zeta * w * t)
    x = decay * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t))
    v = -decay * (w**2 / wd) * np.sin(wd * t)
    return x, v


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# -- run ------------------------------------------------------------------------------------------


def test_run_writes_signals_and_run_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    code, stdout, err = run_cli(["run", str(MASS), "--out", str(out)], capsys)
    assert code == 0, err
    assert err == ""
    assert "signals.csv" in stdout
    header, rows = read_csv(out / "signals.csv")
    assert header == ["time", "x", "v"]
    assert len(rows) == 10001                       # t = 0, 0.001, ..., 10
    assert (out / "signals.csv").read_text().splitlines()[1] == "0.0,1.0,0.0"
    assert rows[-1][0] == 10000 * 1e-3               # time is k * dt, no accumulated drift
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "ok"
    assert info["solver"] == "rk4"
    assert info["dt"] == 1e-3
    assert info["t_end"] == 10.0
    assert info["rows"] == 10001
    assert info["columns"] == ["time", "x", "v"]
    assert info["params"] == pytest.approx({"w": 2.0, "zeta": 0.1, "c": 0.4}, rel=1e-15)
    assert info["format"] == "csv"
    assert not (out / "signals.npz").exists()


def test_bare_diagram_argument_means_run_into_default_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli([str(MASS), "--quiet"], capsys)
    assert code == 0, err
    header, rows = read_csv(tmp_path / "out" / "mass_spring" / "signals.csv")
    assert header == ["time", "x", "v"] and len(rows) == 10001
    assert json.loads((tmp_path / "out" / "mass_spring" / "run.json").read_text())["status"] == "ok"


def test_quiet_prints_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(["run", str(MASS), "--out", str(tmp_path), "--quiet"], capsys)
    assert (code, out, err) == (0, "", "")


def test_csv_round_trips_exactly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["run", str(MASS), "--out", str(tmp_path), "-q"], capsys)
    assert code == 0, err
    _, rows = read_csv(tmp_path / "signals.csv")
    table = np.array(rows)
    rec = Simulation(compile(load(MASS))).run()
    assert table.shape == (len(rec.time), 3)
    assert np.array_equal(table[:, 0], rec.time)      # exact: 17 significant digits
    assert np.array_equal(table[:, 1], rec["x"])
    assert np.array_equal(table[:, 2], rec["v"])


def test_t_end_dt_and_solver_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "euler"
    code, _, err = run_cli(["run", str(MASS), "--t-end", "1", "--dt", "0.01", "--solver", "euler",
                            "--out", str(out), "-q"], capsys)
    assert code == 0, err
    _, rows = read_csv(out / "signals.csv")
    assert len(rows) == 101
    assert [r[0] for r in rows] == [k * 0.01 for k in range(101)]
    # one Euler step from x = 1, v = 0: x1 = x0 + dt v0 = 1, v1 = v0 + dt (-w^2 x0 - c v0) = -0.04
    assert rows[1][1] == pytest.approx(1.0, abs=1e-15)
    assert rows[1][2] == pytest.approx(-0.04, abs=1e-15)
    # second step: x2 = 1 + 0.01 * -0.04 = 0.9996, v2 = -0.04 + 0.01 (-4 * 1 - 0.4 * -0.04) = -0.07984
    assert rows[2][1] == pytest.approx(0.9996, abs=1e-15)
    assert rows[2][2] == pytest.approx(-0.07984, abs=1e-15)
    info = json.loads((out / "run.json").read_text())
    assert (info["solver"], info["dt"], info["t_end"], info["rows"]) == ("euler", 0.01, 1.0, 101)
    # the same run in memory, and it really is not RK4
    rec = Simulation(compile(load(MASS), t_end=1.0, dt=0.01, solver="euler")).run()
    assert np.array_equal(np.array(rows)[:, 1], rec["x"])
    rk4 = Simulation(compile(load(MASS), t_end=1.0, dt=0.01)).run()
    assert abs(rk4["x"][-1] - rec["x"][-1]) > 1e-4


def test_set_param_changes_the_run_as_theory_says(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["run", str(MASS), "--set", "w=3", "--out", str(tmp_path), "-q"], capsys)
    assert code == 0, err
    table = np.array(read_csv(tmp_path / "signals.csv")[1])
    t = table[:, 0]
    x, v = damped(t, w=3.0, zeta=0.1)   # c = 2 zeta w is re-evaluated with the new w
    assert np.max(np.abs(table[:, 1] - x)) < 1e-8
    assert np.max(np.abs(table[:, 2] - v)) < 1e-8
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["params"]["w"] == 3.0
    assert info["params"]["c"] == pytest.approx(0.6, rel=1e-15)
    assert info["overrides"] == {"w": "3"}


def test_set_expression_value(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["run", str(MASS), "--set", "w=2 * 1.5", "--set", "zeta=0.05",
                            "--out", str(tmp_path), "-q"], capsys)
    assert code == 0, err
    table = np.array(read_csv(tmp_path / "signals.csv")[1])
    x, _ = damped(table[:, 0], w=3.0, zeta=0.05)
    assert np.max(np.abs(table[:, 1] - x)) < 1e-8


def test_set_block_parameter(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["run", str(MASS), "--set", "kx.gain=-9", "--out", str(tmp_path), "-q"], capsys)
    assert code == 0, err
    table = np.array(read_csv(tmp_path / "signals.csv")[1])
    # x'' = -9 x - c x' with c = 0.4 still: w = 3, zeta = c / (2 w) = 1/15
    x, v = damped(table[:, 0], w=3.0, zeta=0.4 / 6.0)
    assert np.max(np.abs(table[:, 1] - x)) < 1e-8
    assert np.max(np.abs(table[:, 2] - v)) < 1e-8
    assert json.loads((tmp_path / "run.json").read_text())["params"]["w"] == 2.0


@pytest.mark.parametrize("argv, message, hint", [
    (["--set", "ww=3"], "--set ww: the diagram has no param 'ww'", "did you mean 'w'?"),
    (["--set", "kx.gian=-9"], "a Gain block has no parameter 'gian'", "did you mean 'kx.gain'?"),
    (["--set", "kk.gain=-9"], "there is no block 'kk'", ""),
], ids=["param", "block-param", "block"])
def test_set_unknown_name(argv: list[str], message: str, hint: str, tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(["run", str(MASS), *argv, "--out", str(tmp_path)], capsys)
    assert code == 2
    lines = err.rstrip("\n").split("\n")
    assert lines[0].startswith("<command line>: error: ") and message in lines[0], err
    assert len(lines) <= 2
    if hint:
        assert len(lines) == 2 and lines[1].startswith("  hint: ") and hint in lines[1], err
    assert not (tmp_path / "signals.csv").exists()


@pytest.mark.parametrize("item", ["foo", "w=", "=3", "w"])
def test_set_malformed(item: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["run", str(MASS), "--set", item, "--out", str(tmp_path)], capsys)
    assert code == 2
    assert err.startswith("<command line>: error: ") and "expected NAME=VALUE" in err, err
    assert not (tmp_path / "run.json").exists()


def test_set_value_that_is_not_an_expression(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["validate", str(MASS), "--set", "w=abc def"], capsys)
    assert code == 2
    assert err.startswith("<command line>: error: "), err


@pytest.mark.parametrize("argv, message", [
    (["--dt", "abc"], "--dt 'abc' is not a number"),
    (["--dt", "1 +"], "--dt '1 +' is not a number"),
    (["--t-end", "ww"], "ww"),
    (["--dt", "-0.01"], "dt must be positive"),
    (["--t-end", "-1"], "t_end must be >= 0"),
    (["--dt", "0.0015", "--t-end", "1"], ""),   # valid: only checks it runs (no sampled blocks)
], ids=["dt-abc", "dt-syntax", "t_end-unknown-name", "dt-negative", "t_end-negative", "dt-valid"])
def test_command_line_numbers(argv: list[str], message: str, tmp_path: Path,
                              capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["validate", str(MASS), *argv], capsys)
    if not message:
        assert code == 0, err
        return
    assert code == 2
    assert err.startswith("<command line>: error: ") and message in err, err


def test_out_is_an_existing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An --out that cannot be a folder is a usage error, reported before the run, not a traceback."""
    blocker = tmp_path / "taken"
    blocker.write_text("not a folder")
    for out in (blocker, blocker / "sub"):
        try:
            code = main(["run", str(MASS), "--t-end", "0.01", "--out", str(out), "-q"])
        except OSError as exc:
            pytest.fail(f"--out {out}: main() raised {type(exc).__name__}: {exc}")
        _, err = capsys.readouterr()
        assert code == 2, err
        assert err.startswith("<command line>: error: ") and str(out) in err, err
        assert blocker.read_text() == "not a folder"


@pytest.mark.parametrize("argv", [["--solver", "rk5"], ["--format", "xml"], ["--bogus"]])
def test_bad_options_are_usage_errors(argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(MASS), "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("<command line>: error: ") and "hint: see 'blockrun run --help'" in err, err


def test_no_command_prints_help_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli([], capsys)
    assert code == 2
    assert "usage:" in out and "validate" in out


def test_npz_format(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["run", str(MASS), "--format", "npz", "--out", str(tmp_path), "-q"], capsys)
    assert code == 0, err
    assert not (tmp_path / "signals.csv").exists()
    rec = Simulation(compile(load(MASS))).run()
    with np.load(tmp_path / "signals.npz") as z:
        assert {"time", "x", "v"} <= set(z.files)
        assert np.array_equal(z["time"], rec.time)
        assert np.array_equal(np.asarray(z["x"]).reshape(-1), rec["x"])
        assert np.array_equal(np.asarray(z["v"]).reshape(-1), rec["v"])
        assert z["x"].shape[0] == 10001
    assert json.loads((tmp_path / "run.json").read_text())["format"] == "npz"


def test_vector_record_columns(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = write(tmp_path, "vec.yaml", """\
blockrun: 1
name: vec
simulation: {t_end: 0.05, dt: 0.01}
blocks:
  a: {type: Constant, value: 1.5}
  b: {type: Constant, value: [2.5, -3.0]}
  m: {type: Mux, inputs: [a, b]}
  k: {type: Clock}
record:
  m: m
  t: k
""")
    code, _, err = run_cli(["run", str(d), "--out", str(tmp_path / "csv"), "-q"], capsys)
    assert code == 0, err
    header, rows = read_csv(tmp_path / "csv" / "signals.csv")
    assert header == ["time", "m[0]", "m[1]", "m[2]", "t"]
    assert len(rows) == 6
    for k, row in enumerate(rows):
        assert row == [k * 0.01, 1.5, 2.5, -3.0, k * 0.01]
    code, _, err = run_cli(["run", str(d), "--format", "npz", "--out", str(tmp_path / "npz"), "-q"], capsys)
    assert code == 0, err
    with np.load(tmp_path / "npz" / "signals.npz") as z:
        m = np.asarray(z["m"])
        assert m.size == 18
        assert np.array_equal(m.reshape(6, 3), np.tile([1.5, 2.5, -3.0], (6, 1)))


# -- runtime faults ---------------------------------------------------------------------------------


def test_runtime_fault_sqrt_of_negative(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = write(tmp_path, "fault.yaml", """\
blockrun: 1
name: fault
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  s: {type: Step, time: 0.5, before: 1.0, after: -1.0}
  sq: {type: Sqrt, inputs: [s]}
record:
  root: sq
""")
    out = tmp_path / "o"
    code, stdout, err = run_cli(["run", str(d), "--out", str(out)], capsys)
    assert code == 1
    first = err.splitlines()[0]
    assert "sq.out" in first and "Sqrt" in first and "t = 0.5 s" in first, err
    header, rows = read_csv(out / "signals.csv")
    assert header == ["time", "root"]
    assert len(rows) == 50                       # t = 0 .. 0.49, before the fault
    assert rows[-1] == [49 * 0.01, 1.0]
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed"
    assert "sq.out" in info["message"]
    assert info["rows"] == 50


def test_runtime_fault_division_by_zero(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = write(tmp_path, "div.yaml", """\
blockrun: 1
name: div
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  a: {type: Constant, value: 1.0}
  z: {type: Constant, value: 0.0}
  q: {type: Product, ops: "*/", inputs: [a, z]}
record: [q]
""")
    code, _, err = run_cli(["run", str(d), "--out", str(tmp_path / "o")], capsys)
    assert code == 1
    assert "q.out" in err and "Product" in err and "t = 0 s" in err, err
    header, rows = read_csv(tmp_path / "o" / "signals.csv")
    assert header == ["time", "q"] and rows == []
    assert json.loads((tmp_path / "o" / "run.json").read_text())["status"] == "failed"


def test_runtime_fault_inside_subsystem_names_the_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write(tmp_path, "root.yaml", """\
blockrun: 1
name: root
blocks:
  u: {type: Inport}
  r: {type: Sqrt, inputs: [u]}
  y: {type: Outport, inputs: [r]}
""")
    d = write(tmp_path, "top.yaml", """\
blockrun: 1
name: top
simulation: {t_end: 0.1, dt: 0.01}
blocks:
  c: {type: Ramp, initial: 1.0, slope: -15.0}
  s: {type: Subsystem, diagram: root.yaml, inputs: [c]}
record: {y: s}
""")
    code, _, err = run_cli(["run", str(d), "--out", str(tmp_path / "o")], capsys)
    assert code == 1
    # 1 - 15 t < 0 from t = 0.07 on (t = 0.06 gives 0.1)
    assert "s.r.out" in err and "t = 0.07 s" in err, err
    _, rows = read_csv(tmp_path / "o" / "signals.csv")
    assert len(rows) == 7
    assert json.loads((tmp_path / "o" / "run.json").read_text())["status"] == "failed"


# -- validate, missing files --------------------------------------------------------------------------


def test_validate_ok(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(["validate", str(MASS)], capsys)
    assert code == 0 and err == ""
    assert out.startswith(f"{MASS}: ok")


def test_validate_reports_each_of_several_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("blockrun: 1\nblocks:\n  g: {type: Gian, inputs: []}\n")
    code, out, err = run_cli(["validate", str(MASS), str(bad), str(MASS)], capsys)
    assert code == 2
    assert out.splitlines() == [f"{MASS}: ok" + out.splitlines()[0].split(": ok", 1)[1]] * 2
    assert f"{bad}:3:" in err and "unknown block type 'Gian'" in err
    assert err.rstrip().endswith("1 of 3 diagrams are invalid")
    assert run_cli(["validate", str(MASS), str(MASS)], capsys)[0] == 0


def test_validate_does_not_write(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    assert run_cli(["validate", str(MASS)], capsys)[0] == 0
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", [["run"], ["validate"], []])
def test_missing_diagram_file(command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.yaml"
    code, out, err = run_cli([*command, str(missing), *(["--out", str(tmp_path / "o")] if command != ["validate"]
                                                         else [])], capsys)
    assert code == 2
    assert err.startswith(f"{missing}: error: file not found"), err
    assert len(err.rstrip("\n").split("\n")) <= 2
    assert not (tmp_path / "o").exists()


# -- blocks, schema ---------------------------------------------------------------------------------


def test_blocks_lists_families_and_types(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(["blocks"], capsys)
    assert code == 0
    types = registry.all_types()
    families = {cls.family for cls in types.values()}
    assert {"arithmetic", "continuous", "discrete", "logic", "routing", "sources"} <= families
    for fam in families:
        assert re.search(rf"^{re.escape(fam)}:$", out, re.M), f"family {fam} not listed"
    for name in types:
        assert re.search(rf"^\s+{re.escape(name)}\b", out, re.M), f"type {name} not listed"


def test_blocks_describes_one_type(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(["blocks", "Gain"], capsys)
    assert code == 0
    assert out.startswith("Gain")
    inputs = out[out.index("Inputs:"):out.index("Outputs:")]
    outputs = out[out.index("Outputs:"):out.index("Parameters:")]
    params = out[out.index("Parameters:"):]
    assert re.search(r"^\s+in\b", inputs, re.M)
    assert re.search(r"^\s+out\b", outputs, re.M)
    assert re.search(r"^\s+gain\b", params, re.M)


@pytest.mark.parametrize("type_name", ["TransferFunction", "StateSpace"])
def test_blocks_reference_shows_ports_of_blocks_with_required_params(
        type_name: str, capsys: pytest.CaptureFixture[str]) -> None:
    """Blocks whose ports depend on required params (num/den, A/B/C/D) still have an input and an output."""
    code, out, _ = run_cli(["blocks", type_name], capsys)
    assert code == 0
    inputs = out[out.index("Inputs"):out.index("Outputs")]
    outputs = out[out.index("Outputs"):out.index("Parameters")]
    assert re.search(r"^\s+in\b", inputs, re.M), f"'blockrun blocks {type_name}' lists no input 'in':\n{out}"
    assert re.search(r"^\s+out\b", outputs, re.M), f"'blockrun blocks {type_name}' lists no output 'out':\n{out}"
    assert "inputs: [<signal>]" in out[out.index("Example:"):]


def test_blocks_unknown_type_suggests(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(["blocks", "Gian"], capsys)
    assert code == 2 and out == ""
    lines = err.rstrip("\n").split("\n")
    assert lines[0] == "<command line>: error: unknown block type 'Gian'"
    assert lines[1] == "  hint: did you mean 'Gain'?"


def test_schema_is_json_covering_every_type(capsys: pytest.CaptureFixture[str]) -> None:
    import jsonschema
    import yaml

    code, out, _ = run_cli(["schema"], capsys)
    assert code == 0
    schema = json.loads(out)
    jsonschema.Draft202012Validator.check_schema(schema)
    block = schema["$defs"]["block"]
    branch_types = {b["if"]["properties"]["type"]["const"] for b in block["allOf"]}
    assert branch_types == set(registry.all_types())
    assert set(block["properties"]["type"]["enum"]) == set(registry.all_types())
    validator = jsonschema.Draft202012Validator(schema)
    good = yaml.safe_load(MASS.read_text())
    assert list(validator.iter_errors(good)) == []
    bad = dict(good, blocks=dict(good["blocks"], kx={"type": "Gain", "gian": 2.0, "inputs": ["x"]}))
    assert list(validator.iter_errors(bad)) != []


# -- real processes ----------------------------------------------------------------------------------


def _child(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    exe = [str(CONSOLE_SCRIPT)] if CONSOLE_SCRIPT.exists() else [sys.executable, "-m", "blockrun.engine.app.cli"]
    return subprocess.run([*exe, *args], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_process_exit_codes(tmp_path: Path) -> None:
    """A real process exits with main()'s code: 0 ok, 1 runtime fault, 2 invalid input. (Other
    exit-2 cases, such as 'blocks Gian' and '--solver rk5', are checked through main() above.)"""
    r = _child(["run", str(MASS), "--t-end", "0.1", "--out", "o", "-q"], tmp_path)
    assert (r.returncode, r.stderr) == (0, "")
    assert (tmp_path / "o" / "signals.csv").exists()
    write(tmp_path, "fault.yaml", "blockrun: 1\nsimulation: {t_end: 1.0, dt: 0.01}\nblocks:\n"
                                  "  c: {type: Step, time: 0.05, before: 1.0, after: -1.0}\n"
                                  "  r: {type: Sqrt, inputs: [c]}\nrecord: [r]\n")
    r = _child(["fault.yaml", "--out", "f"], tmp_path)
    assert r.returncode == 1 and "r.out" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert json.loads((tmp_path / "f" / "run.json").read_text())["status"] == "failed"
    assert len((tmp_path / "f" / "signals.csv").read_text().splitlines()) == 1 + 5
    r = _child(["validate", "nope.yaml"], tmp_path)
    assert r.returncode == 2 and r.stderr.startswith("nope.yaml: error: file not found"), r.stderr


def test_module_entry_point(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "blockrun.engine.app.cli", "--version"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.startswith("blockrun ")


# -- sweeps and decimation (added with the batch CLI) ------------------------------------------------

def test_sweep_grid_writes_one_trace_set_per_instance_and_a_summary(tmp_path):
    import csv

    from blockrun.engine import Simulation, compile, load
    path = str(ROOT / "diagrams" / "mass_spring.yaml")
    out = tmp_path / "sw"
    assert main(["run", path, "--sweep", "w=1,2", "--sweep", "zeta=0.1, 0.5", "--t-end", "2",
                 "--out", str(out), "--quiet"]) == 0
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [(r["w"], r["zeta"]) for r in rows] == [("1", "0.1"), ("1", "0.5"), ("2", "0.1"), ("2", "0.5")]
    info = json.loads((out / "run.json").read_text())
    assert info["batch"] == 4 and info["instances"][3] == {"w": "2", "zeta": "0.5"}
    for i, r in enumerate(rows):
        single = Simulation(compile(load(path), params={"w": r["w"], "zeta": r["zeta"]}, t_end=2.0)).run()
        lines = (out / "instances" / f"{i:03d}" / "signals.csv").read_text().splitlines()
        assert len(lines) == len(single.time) + 1
        assert float(r["final x"]) == pytest.approx(single["x"][-1], rel=1e-12, abs=1e-15)


def test_summary_lists_swept_params_in_the_order_given_and_quotes_values_with_commas(tmp_path):
    """#16 item 13: zeta before w as given (not alphabetical); a value 'max(1, 2)' stays one field."""
    import csv
    out = tmp_path / "sw"
    assert main(["run", str(MASS), "--sweep", "zeta=0.1", "--sweep", "w=max(1, 2),3", "--t-end", "0.01",
                 "--out", str(out), "--quiet"]) == 0
    rows = list(csv.reader((out / "summary.csv").open(newline="")))
    assert rows[0][:4] == ["instance", "zeta", "w", "status"]
    assert [r[1:4] for r in rows[1:]] == [["0.1", "max(1, 2)", "ok"], ["0.1", "3", "ok"]]
    assert all(len(r) == len(rows[0]) for r in rows)


def test_sweep_file_and_bad_sweeps(tmp_path):
    path = str(ROOT / "diagrams" / "mass_spring.yaml")
    f = tmp_path / "cases.csv"
    f.write_text("w,kx.gain\n1.5,-2.25\n3,-9\n")
    assert main(["run", path, "--sweep-file", str(f), "--t-end", "0.5", "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0
    assert (tmp_path / "o" / "instances" / "001" / "signals.csv").exists()
    assert main(["run", path, "--sweep", "w", "--out", str(tmp_path / "x")]) == 2
    assert main(["run", path, "--sweep", "nope=1,2", "--out", str(tmp_path / "x")]) == 2
    assert main(["run", path, "--sweep", "w=1,2", "--sweep-file", str(f), "--out", str(tmp_path / "x")]) == 2


def test_sweep_file_with_a_byte_order_mark_reads_its_first_column(tmp_path, capsys):
    """Excel's 'CSV UTF-8' starts with a BOM: the first header cell is still 'w'."""
    f = tmp_path / "cases.csv"
    f.write_bytes("\ufeffw,zeta\r\n1.5,0.2\r\n".encode("utf-8"))
    assert main(["run", str(MASS), "--sweep-file", str(f), "--t-end", "0.1", "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0, capsys.readouterr().err
    assert (tmp_path / "o" / "summary.csv").read_text().splitlines()[0].startswith("instance,w,zeta,")


def test_sweep_file_that_is_not_utf8_is_located_at_the_bad_byte(tmp_path, capsys):
    f = tmp_path / "cases.csv"
    f.write_bytes(b"w,zeta\n1.5,0.2\n2,caf\xe9\n")
    assert main(["run", str(MASS), "--sweep-file", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{f}:3:6: error: file is not valid UTF-8: byte 0xe9" in err and "Traceback" not in err


@pytest.mark.parametrize("kind", ["device", "folder", "fifo"])
def test_sweep_file_that_is_not_a_regular_file_is_refused_at_once(kind, tmp_path):
    """/dev/zero would be read until memory runs out and a FIFO would wait for a writer forever:
    both are refused before reading (in a child process, so that a hang fails within the timeout)."""
    target = {"device": Path("/dev/zero"), "folder": tmp_path, "fifo": tmp_path / "pipe"}[kind]
    if kind == "fifo":
        os.mkfifo(target)
    r = _child(["run", str(MASS), "--sweep-file", str(target), "--out", "o"], tmp_path)
    what = {"device": "a character device", "folder": "a folder", "fifo": "a FIFO (named pipe)"}[kind]
    assert r.returncode == 2 and f"--sweep-file {target}: not a file: {what}" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("table, where, message", [
    ("w,nosuch\n1,2\n", "1:3", "--sweep-file column 2 'nosuch': the diagram has no param 'nosuch'"),
    ("w,kx.gian\n1,2\n", "1:3", "--sweep-file column 2 'kx.gian': a Gain block has no parameter 'gian'"),
    ("w,nope.gain\n1,2\n", "1:3", "--sweep-file column 2 'nope.gain': there is no block 'nope'"),
    ("w, zeta\n1,0.1\n\n2,  1 +\n", "4:5", "params.zeta: "),          # a blank line, then a bad cell
])
def test_sweep_file_errors_point_into_the_file(table, where, message, tmp_path, capsys):
    f = tmp_path / "cases.csv"
    f.write_text(table)
    assert main(["run", str(MASS), "--sweep-file", str(f), "--out", str(tmp_path / "o")]) == 2
    first = capsys.readouterr().err.splitlines()[0]
    assert first.startswith(f"{f}:{where}: error: {message}"), first


def test_a_param_cycle_made_by_set_is_reported_at_the_command_line(capsys):
    assert main(["validate", str(MASS), "--set", "w=c"]) == 2   # c = 2 * zeta * w in the file
    err = capsys.readouterr().err
    assert err.startswith("<command line>: error: params.w: params refer to each other in a cycle: w -> c -> w")
    assert "the value given for 'w' refers back to itself" in err


def test_record_every_decimates_and_keeps_the_last_sample(tmp_path):
    path = str(ROOT / "diagrams" / "mass_spring.yaml")
    assert main(["run", path, "--record-every", "300", "--out", str(tmp_path), "--quiet"]) == 0
    times = [float(line.split(",")[0]) for line in (tmp_path / "signals.csv").read_text().splitlines()[1:]]
    assert times[:3] == [0.0, 0.3, 0.6] and times[-1] == pytest.approx(10.0)
    assert main(["run", path, "--record-every", "0", "--out", str(tmp_path)]) == 2


def test_same_diagram_params_and_seed_give_byte_identical_csv(tmp_path):
    path = str(ROOT / "diagrams" / "quad_fl.yaml")
    noisy = ["--set", "position_sensor.noise_std=0.01", "--set", "position_sensor.seed=7", "--t-end", "2"]
    for name in ("a", "b"):
        assert main(["run", path, *noisy, "--out", str(tmp_path / name), "--quiet"]) == 0
    a, b = (tmp_path / "a" / "signals.csv").read_bytes(), (tmp_path / "b" / "signals.csv").read_bytes()
    assert a == b
    assert main(["run", path, *noisy[:2], "--set", "position_sensor.seed=8", "--t-end", "2",
                 "--out", str(tmp_path / "c"), "--quiet"]) == 0
    assert (tmp_path / "c" / "signals.csv").read_bytes() != a  # the seed matters


def test_on_fault_warn_keeps_going_and_counts_the_faults(tmp_path, capsys):
    d = tmp_path / "blow.yaml"
    d.write_text("""blockrun: 1
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  r: {type: Ramp, slope: -1.0, start: 0.5, initial: 0.0}
  q: {type: Sqrt, inputs: [r]}
record: {q: q, r: r}
""")
    assert main(["run", str(d), "--out", str(tmp_path / "stop"), "--quiet"]) == 1
    assert main(["run", str(d), "--out", str(tmp_path / "warn"), "--on-fault", "warn"]) == 0
    info = json.loads((tmp_path / "warn" / "run.json").read_text())
    assert info["status"] == "ok" and info["faults"] == 50 and "q.out" in info["first_fault"]
    assert len((tmp_path / "warn" / "signals.csv").read_text().splitlines()) == 102
    assert "warning: 50 recorded steps had NaN or Inf" in capsys.readouterr().err


@pytest.mark.parametrize("columns", [60, 100])
def test_blocks_render_for_the_terminal(columns: int, capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """No raw reStructuredText markup, and lines fit the terminal (COLUMNS), for every block type
    and for the table (a single word longer than the width, such as a long formula, may overrun)."""
    monkeypatch.setenv("COLUMNS", str(columns))
    outputs = [(run_cli(["blocks"], capsys)[1], "")]
    outputs += [(run_cli(["blocks", name], capsys)[1], cls.__doc__) for name, cls in registry.all_types().items()]
    for out, doc in outputs:
        # indented docstring lines are literal blocks (formulas), kept as written
        literal = {ln.strip() for ln in inspect.cleandoc(doc or "").splitlines() if ln.startswith(" ")}
        assert "``" not in out
        assert not re.search(r"(?<![`\w])`[^`\n]+`(?![`\w])", out), "a `reference` was printed raw"
        for line in out.splitlines():
            assert len(line) < columns or " " not in line.strip() or line.strip() in literal, \
                f"{len(line)} columns: {line!r}"


def test_blocks_reference_keeps_items_on_their_own_lines(capsys: pytest.CaptureFixture[str],
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "80")
    out = run_cli(["blocks", "Derivative"], capsys)[1]
    assert re.search(r"^  Ports: in \(float", out, re.M)
    assert re.search(r"^  Units: out has the unit of in per second\.$", out, re.M)


def test_the_summary_line_names_run_json_as_well_as_the_signals(tmp_path, capsys, monkeypatch):
    """#16 item 14: a single run and a sweep both say where run.json went."""
    out = tmp_path / "o"
    assert main(["run", str(MASS), "--t-end", "0.01", "--out", str(out)]) == 0
    assert f"wrote {out}/signals.csv and run.json" in capsys.readouterr().out
    assert main(["run", str(MASS), "--t-end", "0.01", "--sweep", "w=1,2", "--out", str(out)]) == 0
    assert f"{out}/summary.csv and run.json" in capsys.readouterr().out
    from blockrun.engine.app import runner
    monkeypatch.setattr(runner, "ONE_BY_ONE_MAX", 1)  # two instances then run as one batch
    assert main(["run", str(MASS), "--t-end", "0.01", "--sweep", "w=1,2", "--out", str(out)]) == 0
    assert f"{out}/summary.csv and run.json" in capsys.readouterr().out
