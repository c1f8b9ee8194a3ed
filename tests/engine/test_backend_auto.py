"""``--backend auto``, the default of ``blockrun run`` (engine/backends/auto.py): C where a
compiler is found and every block has C code, with the fused backend's bytes, a batch's
instances each as run alone; fused for a sweep run one by one, a block without C code, no
compiler, or a C build that fails (one warning line); BLOCKRUN_BACKEND sets the default.
These tests opt in to the default backend (tests/conftest.py sets BLOCKRUN_BACKEND=fused for
every other test)."""
from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import pytest

from blockrun.engine.app.cli import main

SMALL = textwrap.dedent("""\
    blockrun: 1
    name: small
    params: {w: 2.0}
    simulation: {t_end: 0.5, dt: 0.001, solver: rk4}
    blocks:
      x:   {type: Integrator, initial: 1.0, inputs: [v]}
      v:   {type: Integrator, initial: 0.0, inputs: [acc]}
      acc: {type: Gain, gain: -w**2, inputs: [x]}
      s:   {type: Sine, frequency: 3.0}
      a:   {type: Abs, inputs: [s]}
      y:   {type: Sum, signs: "++", inputs: [x, a]}
    record:
      x: x
      y: y
    """)


@pytest.fixture(scope="module")
def c_cache(tmp_path_factory) -> Path:
    """One private cache home for the module: each C library is built once."""
    return tmp_path_factory.mktemp("xdg")


@pytest.fixture
def small(tmp_path, monkeypatch, c_cache) -> Path:
    """The default backend (BLOCKRUN_BACKEND unset), the module's cache home, the diagram file."""
    monkeypatch.delenv("BLOCKRUN_BACKEND")
    monkeypatch.setenv("XDG_CACHE_HOME", str(c_cache))
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    return path


def run(capfd, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capfd.readouterr()
    return code, out, err


def backend_of(folder: str) -> str:
    return json.loads((Path(folder) / "run.json").read_text())["backend"]


def test_auto_runs_c_with_the_fused_bytes(small, capfd):
    code, out, err = run(capfd, "small.yaml", "--out", "auto")
    assert code == 0, err
    assert backend_of("auto") == "c" and "backend c)" in out
    assert run(capfd, "small.yaml", "--out", "fused", "--backend", "fused")[0] == 0
    assert backend_of("fused") == "fused"
    assert Path("auto/signals.csv").read_bytes() == Path("fused/signals.csv").read_bytes()
    assert "warning" not in err


def test_auto_runs_a_batch_on_c_each_instance_as_it_runs_alone(small, capfd):
    code, out, err = run(capfd, "small.yaml", "--out", "mc", "--monte-carlo", "3", "--vary", "w=normal(2, 0.1)",
                         "--seed", "1", "--quiet")
    assert code == 0, err
    assert backend_of("mc") == "c"
    rows = [line.split(",") for line in Path("mc/summary.csv").read_text().splitlines()]
    assert rows[0] == ["instance", "w", "status", "final x", "final y"]
    for i, (_, w, status, final_x, final_y) in enumerate(rows[1:]):
        assert run(capfd, "small.yaml", "--out", f"one{i}", "--set", f"w={w}", "--quiet")[0] == 0
        last = Path(f"one{i}/signals.csv").read_text().splitlines()[-1].split(",")
        assert (status, last[1:]) == ("ok", [final_x, final_y]), i


def test_auto_is_fused_for_a_sweep_run_one_by_one(small, capfd):
    code, out, err = run(capfd, "small.yaml", "--out", "sweep", "--sweep", "w=1,2", "--quiet")
    assert code == 0, err
    assert backend_of("sweep") == "fused"
    assert {backend_of(f"sweep/instances/{i:03d}") for i in range(2)} == {"fused"}


def test_auto_is_fused_for_a_block_without_c_code(small, capfd, monkeypatch):
    from blockrun.engine.model import registry
    monkeypatch.setattr(registry.get("Abs"), "not_traced", "a test's declaration")
    code, out, err = run(capfd, "small.yaml", "--out", "o")
    assert code == 0 and err == "", err
    assert backend_of("o") == "fused" and "backend fused)" in out


def test_auto_is_fused_without_a_c_compiler(small, capfd, monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    code, out, err = run(capfd, "small.yaml", "--out", "o", "--quiet")
    assert (code, out, err) == (0, "", "")
    assert backend_of("o") == "fused"


def test_a_c_build_that_fails_warns_once_and_runs_fused(small, capfd, monkeypatch):
    monkeypatch.setenv("CC", shutil.which("false"))  # found, but every build fails
    code, out, err = run(capfd, "small.yaml", "--out", "o")
    assert code == 0 and "Traceback" not in err
    assert err.splitlines() == ["warning: --backend auto: the C backend cannot build diagram 'small': "
                                "the C compiler failed; running the fused backend instead"]
    assert backend_of("o") == "fused"
    assert run(capfd, "small.yaml", "--out", "f", "--backend", "fused", "--quiet")[0] == 0
    assert Path("o/signals.csv").read_bytes() == Path("f/signals.csv").read_bytes()


def test_blockrun_backend_sets_the_default_and_backend_overrides_it(small, capfd, monkeypatch):
    monkeypatch.setenv("BLOCKRUN_BACKEND", "interpreted")
    assert run(capfd, "small.yaml", "--out", "env", "--t-end", "0.01", "--quiet")[0] == 0
    assert backend_of("env") == "interpreted"
    assert run(capfd, "small.yaml", "--out", "opt", "--t-end", "0.01", "--quiet", "--backend", "c")[0] == 0
    assert backend_of("opt") == "c"


def test_a_bad_blockrun_backend_is_refused(small, capfd, monkeypatch):
    monkeypatch.setenv("BLOCKRUN_BACKEND", "gpu")
    code, out, err = run(capfd, "small.yaml", "--out", "o")
    assert code == 2 and out == "" and "Traceback" not in err
    assert err.splitlines()[0] == ("<command line>: error: environment variable BLOCKRUN_BACKEND='gpu': "
                                   "expected one of auto, fused, numba, c, interpreted")
    assert not Path("o").exists()


def test_the_embedding_api_and_a_batch(small, capfd):
    from blockrun.engine import compile, load
    from blockrun.engine.app.runner import simulation_for
    from blockrun.engine.backends import start
    d = load("small.yaml")
    assert start(compile(d), "auto").backend == "c"
    assert start(compile(d), "fused").backend == "fused"  # start's default stays fused
    assert simulation_for(compile(d, batch=[{}, {"w": 3.0}]), "auto").backend == "c"


def test_fly_keeps_its_backends(capfd):
    from blockrun.engine.app.cliparser import build_parser
    assert build_parser().parse_args(["fly", "x.yaml"]).backend == "fused"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["fly", "x.yaml", "--backend", "auto"])
    capfd.readouterr()


@pytest.mark.parametrize("cached", [False, True])
def test_backend_c_on_a_block_without_c_code_is_refused_naming_it(small, capfd, monkeypatch, tmp_path, cached):
    """--backend c keeps its meaning: no fallback, a clear error, also from a compile cache entry
    that says the plan has no C code."""
    from blockrun.engine.model import registry
    monkeypatch.setattr(registry.get("Abs"), "not_traced", "a test's declaration")
    if cached:
        monkeypatch.setenv("BLOCKRUN_COMPILE_CACHE", "1")
        assert run(capfd, "small.yaml", "--out", "first", "--backend", "c")[0] == 2
        from blockrun.engine.plan import ccode

        def no_generator(*args, **kwargs):
            raise AssertionError("the C generator ran on a cache hit")
        monkeypatch.setattr(ccode, "generate_c", no_generator)  # the entry says why there is no C
    code, out, err = run(capfd, "small.yaml", "--out", "o", "--backend", "c")
    assert code == 2 and out == "" and "Traceback" not in err
    assert err.splitlines()[0].startswith("<command line>: error: --backend c: the C backend cannot run "
                                          "diagram 'small': no C code for")
    assert "a (Abs: a test's declaration)" in err and "hint: use --backend auto" in err
