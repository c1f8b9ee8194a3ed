"""The catalogue of malformed diagrams in ``tests/diagrams/bad/``: every one must be
refused by ``blockrun validate`` with exit code 2 and a single located message.

Each case file starts with a block of comment lines that say what to expect:

    # expect: <substring of the error line>      (repeatable; all must appear)
    # line: N                                    the line the error points at;
                                                 'N|M' accepts either, 'any' any line;
                                                 no '# line:' means a file-level error
    # hint: <substring of the hint line>         (repeatable)
    # reject: <substring>                        must NOT be in the error line (repeatable)
    # file: sub/other.yaml                       the error is in this file (relative to the case)
    # run: subprocess                            only run in a child process, with a time limit

Subsystem files the cases include live in ``bad/sub/`` and are not cases themselves.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from blockrun.engine.app.cli import main

BAD = Path(__file__).parent / "bad"
CASES = sorted(BAD.glob("*.yaml"))

# A few also run as a real `python -m blockrun.engine.app.cli` process (relative path, cwd = bad/):
# where a real process could differ from main() in this one (code that would run, recursion
# depth, the encoding of bytes that are not UTF-8); every case runs in process above.
SUBPROCESS_CASES = {"python_tag", "expression_import", "recursive_a", "not_utf8"}
SUBPROCESS_TIMEOUT_S = 30
SUBPROCESS_MEMORY_BYTES = 4 << 30


@dataclass
class Expect:
    messages: list[str] = field(default_factory=list)
    lines: set[int] | None = None     # None: file-level error (no line)
    any_line: bool = False
    hints: list[str] = field(default_factory=list)
    rejects: list[str] = field(default_factory=list)
    file: str | None = None           # relative to the case file's folder
    subprocess_only: bool = False


def read_expect(path: Path) -> Expect:
    exp = Expect()
    text = path.read_bytes().decode("utf-8", errors="replace")
    for raw in text.splitlines():
        if not raw.startswith("#"):
            break
        key, sep, value = raw[1:].strip().partition(":")
        if not sep:
            continue
        key, value = key.strip(), value.strip()
        if key == "expect":
            exp.messages.append(value)
        elif key == "line":
            if value == "any":
                exp.any_line = True
            else:
                exp.lines = {int(v) for v in value.split("|")}
        elif key == "hint":
            exp.hints.append(value)
        elif key == "reject":
            exp.rejects.append(value)
        elif key == "file":
            exp.file = value
        elif key == "run":
            assert value == "subprocess", f"{path.name}: unknown '# run: {value}'"
            exp.subprocess_only = True
    return exp


def check_output(shown: str, code: int, out: str, err: str, exp: Expect) -> None:
    """The contract of a refused diagram: exit 2, one error line (+ an optional hint), no traceback."""
    everything = out + err
    assert "Traceback" not in everything, everything
    assert code == 2, f"exit code {code}, stderr:\n{err}"
    assert out.strip() == "", f"nothing on stdout for a refused diagram, got:\n{out}"
    lines = err.rstrip("\n").split("\n")
    assert 1 <= len(lines) <= 2, f"expected the error and at most a hint line, got:\n{err}"
    first = lines[0]
    if len(lines) == 2:
        assert lines[1].startswith("  hint: "), f"second line must be the hint:\n{err}"
    if exp.lines is None and not exp.any_line:
        assert re.match(rf"^{re.escape(shown)}: error: ", first), \
            f"expected a file-level error '{shown}: error: ...', got:\n{first}"
    else:
        m = re.match(rf"^{re.escape(shown)}:(\d+):(\d+): error: ", first)
        assert m, f"expected '{shown}:LINE:COL: error: ...', got:\n{first}"
        assert int(m.group(2)) >= 1, first
        if not exp.any_line:
            assert int(m.group(1)) in exp.lines, \
                f"error points at line {m.group(1)}, expected line {sorted(exp.lines)}:\n{first}"
    for sub in exp.messages:
        assert sub in first, f"expected {sub!r} in the error line:\n{first}"
    for sub in exp.rejects:
        assert sub not in first, f"{sub!r} must not be in the error line:\n{first}"
    for sub in exp.hints:
        assert len(lines) == 2 and sub in lines[1], f"expected {sub!r} in the hint line:\n{err}"


def shown_path(passed: str, exp: Expect) -> str:
    """The file name the error must start with, as the engine spells it from the path it was given."""
    if exp.file is None:
        return passed
    return str(Path(passed).parent / exp.file)


def test_catalogue_is_complete() -> None:
    assert len(CASES) >= 35
    for path in CASES:
        exp = read_expect(path)
        assert exp.messages, f"{path.name}: no '# expect:' line"
    names = {p.stem for p in CASES}
    assert SUBPROCESS_CASES <= names


IN_PROCESS = [p for p in CASES if not read_expect(p).subprocess_only]


@pytest.mark.parametrize("path", IN_PROCESS, ids=[p.stem for p in IN_PROCESS])
def test_bad_diagram_in_process(path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    exp = read_expect(path)
    try:
        code = main(["validate", str(path)])
    except BaseException as exc:  # the CLI must turn every diagram error into a message and exit 2
        out, err = capfd.readouterr()
        pytest.fail(f"main() raised {type(exc).__name__}: {exc}\nstdout:\n{out}\nstderr:\n{err}")
    out, err = capfd.readouterr()
    check_output(shown_path(str(path), exp), code, out, err, exp)
    assert "PWNED" not in out + err


def _limit_memory() -> None:  # pragma: no cover - runs in the child
    import resource
    resource.setrlimit(resource.RLIMIT_AS, (SUBPROCESS_MEMORY_BYTES, SUBPROCESS_MEMORY_BYTES))


def _run_child(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONIOENCODING="utf-8")
    try:
        return subprocess.run([sys.executable, "-m", "blockrun.engine.app.cli", *args], cwd=cwd, env=env,
                              capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S,
                              preexec_fn=_limit_memory if os.name == "posix" else None)
    except subprocess.TimeoutExpired:
        pytest.fail(f"'blockrun {' '.join(args)}' did not finish within {SUBPROCESS_TIMEOUT_S} s")


CHILD = [p for p in CASES if p.stem in SUBPROCESS_CASES or read_expect(p).subprocess_only]


@pytest.mark.parametrize("path", CHILD, ids=[p.stem for p in CHILD])
def test_bad_diagram_subprocess(path: Path) -> None:
    exp = read_expect(path)
    r = _run_child(["validate", path.name], cwd=path.parent)
    check_output(shown_path(path.name, exp), r.returncode, r.stdout, r.stderr, exp)
    assert "PWNED" not in r.stdout + r.stderr


def test_tags_and_expressions_never_execute(tmp_path: Path) -> None:
    """A YAML tag or an expression that would run a shell command must be refused before it runs."""
    marker = tmp_path / "executed"
    cases = {
        "tag.yaml": f'blockrun: 1\nblocks:\n  c: {{type: Constant, value: !!python/object/apply:os.system '
                    f'["touch {marker}"]}}\n',
        "expr.yaml": f'blockrun: 1\nblocks:\n  c: {{type: Constant, value: '
                     f'"__import__(\'os\').system(\'touch {marker}\')"}}\n',
        "param.yaml": f'blockrun: 1\nparams:\n  k: "__import__(\'os\').system(\'touch {marker}\')"\n'
                      f'blocks:\n  c: {{type: Constant, value: k}}\n',
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        r = _run_child(["validate", name], cwd=tmp_path)
        assert r.returncode == 2, r.stderr
        assert re.match(rf"^{re.escape(name)}:3:\d+: error: ", r.stderr), r.stderr
        assert "Traceback" not in r.stderr
        assert not marker.exists(), f"{name}: the command ran"
