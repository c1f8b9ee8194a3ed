"""The command-line half of the bad-input catalogue: a bad value for every option of every
command. Each case must end like a refused diagram: exit 2, nothing on stdout, one error line
(`<command line>: error: ...`, or `FILE:LINE:COL: error: ...` when the error is inside a file
the option names) and at most one hint line, never a traceback.

`test_every_option_has_a_case` reads the options from the parser itself, so an option added
later without a case here fails the suite.
"""
from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from blockrun.engine.app.cli import main
from blockrun.engine.app.cliparser import build_parser

ROOT = Path(__file__).resolve().parents[2]
MASS = str(ROOT / "diagrams" / "mass_spring.yaml")

# (command, option or "<positional name>", argv after the command, substring of the error line).
# In argv, {tmp} is a fresh folder, {file} an existing plain file, {run} a finished run's folder.
CASES: list[tuple[str, str, list[str], str]] = [
    ("", "--version", ["--version=3"], "ignored explicit argument '3'"),
    ("", "<command>", ["--bogus"], "unrecognized arguments: --bogus"),
    ("run", "<diagram>", ["{tmp}/missing.yaml"], "file not found"),
    ("run", "--set", [MASS, "--set", "w"], "--set 'w': expected NAME=VALUE"),
    ("run", "--set", [MASS, "--set", "nosuch=1"], "the diagram has no param 'nosuch'"),
    ("run", "--set", [MASS, "--set", "w=[1, 2"], "invalid YAML"),
    ("run", "--set", [MASS, "--set", "w=[1, 012]"], "012: a number with a leading zero is not accepted"),
    ("run", "--t-end", [MASS, "--t-end", "ten"], "--t-end 'ten' is not a number"),
    ("run", "--t-end", [MASS, "--t-end", "-1"], "t_end must be >= 0"),
    ("run", "--dt", [MASS, "--dt", "0"], "dt must be positive"),
    ("run", "--dt", [MASS, "--dt", "fast"], "--dt 'fast' is not a number"),
    ("run", "--solver", [MASS, "--solver", "rk5"], "argument --solver: invalid choice: 'rk5'"),
    ("run", "--limit", [MASS, "--limit", "blcks=1"], "unknown limit 'blcks'"),
    ("run", "--out", [MASS, "--out", "{file}"], "cannot create the output folder"),
    ("run", "--format", [MASS, "--format", "xml"], "argument --format: invalid choice: 'xml'"),
    ("run", "--force", [MASS, "--force=yes"], "ignored explicit argument 'yes'"),
    ("run", "--plot", [MASS, "--plot=yes"], "ignored explicit argument 'yes'"),
    ("run", "--plot-format", [MASS, "--plot-format", "gif"], "argument --plot-format: invalid choice: 'gif'"),
    ("run", "--quiet", [MASS, "--quiet=yes"], "ignored explicit argument 'yes'"),
    ("run", "--backend", [MASS, "--backend", "gpu"], "argument --backend: invalid choice: 'gpu'"),
    ("run", "--on-fault", [MASS, "--on-fault", "ignore"], "argument --on-fault: invalid choice: 'ignore'"),
    ("run", "--record-every", [MASS, "--record-every", "0"], "--record-every must be at least 1"),
    ("run", "--record-every", [MASS, "--record-every", "often"], "argument --record-every: invalid int value"),
    ("run", "--sweep", [MASS, "--sweep", "w"], "--sweep 'w': expected NAME=V1,V2,..."),
    ("run", "--sweep", [MASS, "--sweep", "nosuch=1,2"], "the diagram has no param 'nosuch'"),
    ("run", "--sweep-file", [MASS, "--sweep-file", "{tmp}/missing.csv"], "--sweep-file"),
    ("run", "--sweep-file", [MASS, "--sweep-file", "{csv}"], "row has 1 values for 2 columns"),
    ("run", "--monte-carlo", [MASS, "--monte-carlo", "many"], "argument --monte-carlo: invalid int value"),
    ("run", "--monte-carlo", [MASS, "--monte-carlo", "3"], "--monte-carlo: nothing to vary"),
    ("run", "--monte-carlo", [MASS, "--monte-carlo", "-3", "--vary", "w=1,2"], "expected a number of draws >= 1"),
    ("run", "--vary", [MASS, "--vary", "w=normal(1, 0.1)"], "--vary needs --monte-carlo N"),
    ("run", "--vary", [MASS, "--monte-carlo", "2", "--vary", "w=gauss(1, 2)"], "unknown distribution 'gauss'"),
    ("run", "--vary", [MASS, "--monte-carlo", "2", "--vary", "nosuch=1,2"], "no param 'nosuch'"),
    ("run", "--seed", [MASS, "--seed", "x"], "argument --seed: invalid int value"),
    ("run", "--seed", [MASS, "--monte-carlo", "2", "--vary", "w=1,2", "--seed", "-1"], "--seed must be"),
    ("run", "--keep-traces", [MASS, "--keep-traces=1"], "ignored explicit argument '1'"),
    ("run", "--executor", [MASS, "--executor", "spark"], "argument --executor: invalid choice"),
    ("run", "--executor", [MASS, "--executor", "dask"], "--executor dask runs batches"),
    ("run", "--workers", [MASS, "--workers", "x"], "argument --workers: invalid int value"),
    ("run", "--workers", [MASS, "--workers", "2"], "--workers needs --executor dask"),
    ("run", "--chunk", [MASS, "--sweep", "w=1,2", "--executor", "dask", "--chunk", "0"], "--chunk 0: expected a whole"),
    ("run", "--scheduler", [MASS, "--scheduler", "tcp://127.0.0.1:9"], "--scheduler needs --executor dask"),
    ("run", "--sticks", [MASS, "--sticks", "{tmp}/missing.csv"], "No such file"),
    ("run", "--sticks", [MASS, "--sticks", "{csv}"], "sticks file column 1 is"),
    ("fly", "<diagram>", ["{tmp}/missing.yaml", "--port", "0"], "file not found"),
    ("fly", "--set", [MASS, "--port", "0", "--set", "nosuch=1"], "the diagram has no param 'nosuch'"),
    ("fly", "--t-end", [MASS, "--port", "0", "--t-end", "ten"], "--t-end 'ten' is not a number"),
    ("fly", "--dt", [MASS, "--port", "0", "--dt", "0"], "dt must be positive"),
    ("fly", "--solver", [MASS, "--solver", "rk5"], "argument --solver: invalid choice: 'rk5'"),
    ("fly", "--limit", [MASS, "--limit", "blcks=1"], "unknown limit 'blcks'"),
    ("fly", "--port", [MASS, "--port", "http"], "argument --port: invalid int value"),
    ("fly", "--host", [MASS, "--port", "0", "--host", "256.0.0.1"], "cannot listen"),
    ("fly", "--speed", [MASS, "--speed", "20"], "--speed 20: must be from 0.1 to 10"),
    ("fly", "--open", [MASS, "--open=yes"], "ignored explicit argument 'yes'"),
    ("fly", "--out", [MASS, "--port", "0", "--out", "{file}"], "cannot create the output folder"),
    ("fly", "--format", [MASS, "--format", "npz"], "argument --format: invalid choice: 'npz'"),
    ("fly", "--backend", [MASS, "--backend", "gpu"], "argument --backend: invalid choice: 'gpu'"),
    ("fly", "--failsafe", [MASS, "--failsafe", "-1"], "--failsafe -1: must be more than 0"),
    ("fly", "--verbose", [MASS, "--verbose=yes"], "ignored explicit argument 'yes'"),
    ("view", "<outdir>", ["{tmp}/missing", "--html", "{tmp}/x.html"], "no such folder"),
    ("view", "--html", ["{run}", "--html", "{tmp}/no/such/folder/x.html"], "cannot write"),
    ("view", "--port", ["{run}", "--port", "http"], "argument --port: invalid int value"),
    ("view", "--host", ["{run}", "--port", "0", "--host", "256.0.0.1"], "cannot listen"),
    ("view", "--open", ["{run}", "--open=yes"], "ignored explicit argument 'yes'"),
    ("validate", "<diagrams>", ["{tmp}/missing.yaml"], "file not found"),
    ("validate", "--set", [MASS, "--set", "=1"], "expected NAME=VALUE"),
    ("validate", "--t-end", [MASS, "--t-end", "1/0"], "--t-end '1/0' is not a number"),
    ("validate", "--dt", [MASS, "--dt", "-0.1"], "dt must be positive"),
    ("validate", "--solver", [MASS, "--solver", "euler2"], "invalid choice: 'euler2'"),
    ("validate", "--limit", [MASS, "--limit", "blocks=-3"], "expected a positive integer"),
    ("blocks", "<type>", ["Gian"], "unknown block type 'Gian'"),
    ("blocks", "<type>", ["Gain", "Sum"], "unrecognized arguments: Sum"),
    ("schema", "<none>", ["extra"], "unrecognized arguments: extra"),
    ("compile", "<diagram>", ["{tmp}/missing.yaml"], "file not found"),
    ("compile", "--set", [MASS, "--set", "kx.gian=1"], "a Gain block has no parameter 'gian'"),
    ("compile", "--t-end", [MASS, "--t-end", "x"], "is not a number"),
    ("compile", "--dt", [MASS, "--dt", "nan"], "--dt 'nan' is not a number"),
    ("compile", "--solver", [MASS, "--solver", "rk45"], "invalid choice: 'rk45'"),
    ("compile", "--limit", [MASS, "--limit", "steps"], "expected NAME=VALUE"),
    ("compile", "--emit", [MASS, "--emit", "c"], "argument --emit: invalid choice: 'c'"),
    ("compile", "--batch", [MASS, "--batch", "0"], "--batch must be at least 1"),
    ("plot", "<outdir>", ["{tmp}/no_run"], "no_run"),
    ("plot", "--format", ["{run}", "--format", "bmp"], "argument --format: invalid choice: 'bmp'"),
    ("plot", "--out", ["{run}", "--out", "{file}"], "cannot"),
    ("plot", "--diagram", ["{run}", "--diagram", "{tmp}/missing.yaml"], "file not found"),
    ("plot", "--compare", ["{run}", "--compare", "{tmp}/no_such_run"], "no such folder"),
    ("plot", "--quiet", ["{run}", "--quiet=1"], "ignored explicit argument '1'"),
    ("plot", "--each", ["{run}", "--each=1"], "ignored explicit argument '1'"),
    ("plot", "--color-by", ["{run}", "--color-by"], "argument --color-by: expected one argument"),
    ("plot", "--limit", ["{run}", "--limit", "nesting=deep"], "expected a positive integer"),
    ("edit", "<diagram>", ["{tmp}/missing.yaml", "--apply", "{file}"], "file not found"),
    ("edit", "--port", [MASS, "--port", "http"], "argument --port: invalid int value"),
    ("edit", "--host", [MASS, "--port", "0", "--host", "256.0.0.1"], "cannot listen"),
    ("edit", "--open", [MASS, "--open=yes"], "ignored explicit argument 'yes'"),
    ("edit", "--apply", [MASS, "--apply", "{tmp}/missing.json"], "file not found"),
    ("edit", "--apply", [MASS, "--apply", "{file}"], "invalid JSON: Expecting value"),
    ("edit", "--allow-invalid", [MASS, "--allow-invalid=yes"], "ignored explicit argument 'yes'"),
    ("edit", "--limit", [MASS, "--limit", "blcks=1"], "unknown limit 'blcks'"),
    ("graph", "<diagram>", ["{tmp}/missing.yaml", "-o", "{tmp}/g.svg"], "file not found"),
    ("graph", "--output", [MASS], "the following arguments are required: -o/--output"),
    ("graph", "--output", [MASS, "-o", "{file}/g.svg"], "cannot write"),
    ("graph", "--format", [MASS, "-o", "{tmp}/g.svg", "--format", "jpg"], "invalid choice: 'jpg'"),
    ("graph", "--expand", [MASS, "-o", "{tmp}/g.svg", "--expand=all"], "ignored explicit argument 'all'"),
    ("graph", "--quiet", [MASS, "-o", "{tmp}/g.svg", "--quiet=no"], "ignored explicit argument 'no'"),
    ("graph", "--limit", [MASS, "-o", "{tmp}/g.svg", "--limit", "blocks=2"], "more than 2 blocks"),
    ("export", "<kind>", ["ssp", MASS, "-o", "{tmp}/m.fmu"], "argument kind: invalid choice: 'ssp'"),
    ("export", "<diagram>", ["fmu", "{tmp}/missing.yaml", "-o", "{tmp}/m.fmu"], "file not found"),
    ("export", "--output", ["fmu", MASS], "the following arguments are required: -o/--output"),
    ("export", "--output", ["fmu", MASS, "-o", "{tmp}/m.zip"], "an FMU file name ends in .fmu"),
    ("export", "--output", ["fmu", MASS, "-o", "{file}/m.fmu"], "does not exist"),
    ("export", "--fmi", ["fmu", MASS, "-o", "{tmp}/m.fmu", "--fmi", "3.0"], "argument --fmi: invalid choice: '3.0'"),
    ("export", "--set", ["fmu", MASS, "-o", "{tmp}/m.fmu", "--set", "nosuch=1"], "the diagram has no param 'nosuch'"),
    ("export", "--t-end", ["fmu", MASS, "-o", "{tmp}/m.fmu", "--t-end", "ten"], "--t-end 'ten' is not a number"),
    ("export", "--dt", ["fmu", MASS, "-o", "{tmp}/m.fmu", "--dt", "0"], "dt must be positive"),
    ("export", "--solver", ["fmu", MASS, "-o", "{tmp}/m.fmu", "--solver", "rk5"], "invalid choice: 'rk5'"),
    ("export", "--limit", ["fmu", MASS, "-o", "{tmp}/m.fmu", "--limit", "blcks=1"], "unknown limit 'blcks'"),
    ("export", "--quiet", ["fmu", MASS, "-o", "{tmp}/m.fmu", "--quiet=yes"], "ignored explicit argument 'yes'"),
]


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    ap = build_parser()
    action = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    return {"": ap, **action.choices}


def _options(parser: argparse.ArgumentParser) -> set[str]:
    names = set()
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            names.add(max(action.option_strings, key=len))
        else:
            names.add(f"<{action.dest}>")
    return names


def test_every_option_has_a_case() -> None:
    covered = {(cmd, opt) for cmd, opt, _, _ in CASES}
    missing = []
    for cmd, parser in _subparsers().items():
        opts = _options(parser) or {"<none>"}
        if cmd == "":
            opts = {o for o in opts} | {"<command>"}
        missing += [(cmd, o) for o in sorted(opts) if (cmd, o) not in covered]
    assert not missing, f"options without a bad-value case: {missing}"


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run")
    assert main(["run", MASS, "--t-end", "0.01", "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.parametrize("cmd, opt, argv, message", CASES,
                         ids=[f"{c or 'blockrun'}{o}-{i}" for i, (c, o, _, _) in enumerate(CASES)])
def test_bad_option_value(cmd: str, opt: str, argv: list[str], message: str, tmp_path: Path,
                          finished_run: Path, capfd: pytest.CaptureFixture[str]) -> None:
    plain = tmp_path / "plain.txt"
    plain.write_text("not a folder")
    csv = tmp_path / "sweep.csv"
    csv.write_text("w,zeta\n1,0.1\n2\n")
    subst = {"{tmp}": str(tmp_path), "{file}": str(plain), "{run}": str(finished_run), "{csv}": str(csv)}

    def fill(a: str) -> str:
        for k, v in subst.items():
            a = a.replace(k, v)
        return a
    args = ([cmd] if cmd else []) + [fill(a) for a in argv]
    if cmd == "run" and "--out" not in argv:
        args += ["--out", str(tmp_path / "out")]
    try:
        code = main(args)
    except BaseException as exc:  # noqa: BLE001 - any escape is the defect under test
        out, err = capfd.readouterr()
        pytest.fail(f"main({args}) raised {type(exc).__name__}: {exc}\n{err}")
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err
    assert code == 2, f"exit {code}\n{err}"
    assert out == "", out
    lines = err.rstrip("\n").split("\n")
    assert 1 <= len(lines) <= 2, err
    assert re.match(r"^(<command line>|.+?:\d+:\d+|.+?): error: ", lines[0]), lines[0]
    assert message in lines[0], f"expected {message!r} in:\n{lines[0]}"
    if len(lines) == 2:
        assert lines[1].startswith("  hint: "), err


@pytest.mark.parametrize("value", ["gpu", "Fused", "c,fused"])
def test_a_bad_blockrun_backend_variable(value: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                         capfd: pytest.CaptureFixture[str]) -> None:
    """BLOCKRUN_BACKEND stands in for --backend when it is not given: a bad value is refused
    like a bad --backend, before anything runs."""
    monkeypatch.setenv("BLOCKRUN_BACKEND", value)
    code = main(["run", MASS, "--out", str(tmp_path / "out")])
    out, err = capfd.readouterr()
    assert code == 2 and out == "" and "Traceback" not in err
    lines = err.rstrip("\n").split("\n")
    assert len(lines) == 2 and lines[1].startswith("  hint: unset BLOCKRUN_BACKEND"), err
    assert lines[0] == (f"<command line>: error: environment variable BLOCKRUN_BACKEND={value!r}: "
                        "expected one of auto, fused, numba, c, interpreted")
    assert not (tmp_path / "out").exists()
    assert main(["run", MASS, "--out", str(tmp_path / "out"), "--t-end", "0.01", "--quiet",
                 "--backend", "fused"]) == 0  # --backend wins over the variable
