"""The compile cache (engine/backends/compilecache.py): a hit gives the same run, and anything
stale, corrupt or not private is ignored and rebuilt, never trusted."""
from __future__ import annotations

import hashlib
import io
import json
import marshal
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from blockrun.engine.app.cli import main
from blockrun.engine.backends import compilecache as cc
from blockrun.engine.backends.cachedir import CacheWarning

from ..conftest import ROOT

MAIN = textwrap.dedent("""\
    blockrun: 1
    name: cached
    params: {w: 2.0}
    simulation: {t_end: 0.05, dt: 0.001, solver: rk4}
    blocks:
      osc: {type: Subsystem, diagram: osc.yaml, params: {w: w}}
    record:
      x: osc.x
    """)
SUB = textwrap.dedent("""\
    blockrun: 1
    name: osc
    params: {w: 1.0}
    blocks:
      x:   {type: Integrator, initial: 1.0, inputs: [v]}
      v:   {type: Integrator, initial: 0.0, inputs: [acc]}
      acc: {type: Gain, gain: -w**2, inputs: [x]}
      x_out: {type: Outport, inputs: [x]}
    """)
OPTIONS = dict(t_end=None, dt=None, solver=None)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A private cache home of this test's own, with the cache switched on; the diagram files."""
    home = tmp_path / "xdg"
    home.mkdir()
    monkeypatch.setenv("XDG_CACHE_HOME", str(home))
    monkeypatch.setenv(cc.ENV, "1")
    (tmp_path / "main.yaml").write_text(MAIN)
    (tmp_path / "osc.yaml").write_text(SUB)
    monkeypatch.chdir(tmp_path)
    return home / "blockrun" / "compile"


def build(sets=None, **options):
    return cc.compiled("main.yaml", sets or {}, {**OPTIONS, **options}, fused=True)


def entries(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix == ".bin")


def final_x(made) -> float:
    from blockrun.engine import FusedSimulation
    return float(FusedSimulation(made.plan, made.code).run()["x"][-1])


def rewrite(entry: Path, change) -> None:
    """Unpickle the entry, let `change` edit it, write it back with a correct header (as if
    someone who can write the folder did)."""
    head, _, payload = entry.read_bytes().partition(b"\n")
    data = cc._Unpickler(io.BytesIO(payload)).load()
    change(data)
    buf = io.BytesIO()
    cc._Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(data)
    payload = buf.getvalue()
    entry.write_bytes(cc.MAGIC + b" " + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload)


def test_second_build_is_a_hit_with_the_same_plan_and_code(cache):
    first = build()
    second = build()
    assert (first.hit, second.hit) == (False, True)
    assert second.code.source == first.code.source and second.code.sha256 == first.code.sha256
    assert second.plan.n_steps == first.plan.n_steps and second.diagram.name == "cached"
    assert final_x(second) == final_x(first)
    assert len(entries(cache)) == 1
    assert oct(os.stat(entries(cache)[0]).st_mode & 0o777) == "0o600"


def test_the_cli_run_from_the_cache_writes_the_same_signals(cache, tmp_path):
    assert main(["main.yaml", "--out", "a", "--quiet"]) == 0
    assert main(["main.yaml", "--out", "b", "--quiet"]) == 0
    assert len(entries(cache)) == 1
    assert (tmp_path / "a" / "signals.csv").read_bytes() == (tmp_path / "b" / "signals.csv").read_bytes()


@pytest.mark.parametrize("change", ["main", "sub", "set", "t_end", "solver"])
def test_anything_compile_depends_on_changes_the_result(cache, tmp_path, change):
    before = build()
    sets, options = {}, {}
    if change == "main":
        (tmp_path / "main.yaml").write_text(MAIN.replace("w: 2.0", "w: 3.0"))
    elif change == "sub":
        (tmp_path / "osc.yaml").write_text(SUB.replace("initial: 1.0", "initial: 2.0"))
    elif change == "set":
        sets = {"w": "3.0"}
    elif change == "t_end":
        options = {"t_end": 0.02}
    else:
        options = {"solver": "euler"}
    after = build(sets, **options)
    assert not after.hit
    assert final_x(after) != final_x(before)
    assert build(sets, **options).hit  # and the new entry is used from then on


def test_an_edited_engine_misses(cache, monkeypatch):
    build()
    monkeypatch.setattr(cc, "code_fingerprint", lambda: "edited")
    assert not build().hit


def test_a_changed_block_module_misses(cache):
    build()
    rewrite(entries(cache)[0], lambda e: e.update(modules=[(f, size + 1, mtime) for f, size, mtime in e["modules"]]))
    assert not build().hit


@pytest.mark.parametrize("damage", ["flip", "truncate", "header", "empty", "not a pickle"])
def test_a_corrupt_entry_is_ignored_and_rebuilt(cache, damage):
    good = build()
    entry = entries(cache)[0]
    data = entry.read_bytes()
    if damage == "flip":
        data = data[:-100] + bytes([data[-100] ^ 0xFF]) + data[-99:]
    elif damage == "truncate":
        data = data[: len(data) // 2]
    elif damage == "header":
        data = b"blockrun-compile-cache " + b"0" * 64 + data[data.index(b"\n"):]
    elif damage == "empty":
        data = b""
    else:
        payload = b"this is not a pickle"
        data = cc.MAGIC + b" " + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload
    entry.write_bytes(data)
    again = build()
    assert not again.hit and final_x(again) == final_x(good)
    assert build().hit  # rebuilt: the entry was rewritten whole


def test_code_whose_source_does_not_match_its_hash_never_runs(cache, monkeypatch):
    build()
    monkeypatch.delenv("BLOCKRUN_PLANTED", raising=False)
    planted = marshal.dumps(compile("import os\nos.environ['BLOCKRUN_PLANTED'] = '1'\n", "<planted>", "exec"))

    def plant(e):
        e["code"]["bytecode"] = planted
        e["code"]["source"] += "\n# changed\n"
    rewrite(entries(cache)[0], plant)
    again = build()
    assert not again.hit and "BLOCKRUN_PLANTED" not in os.environ


def test_an_entry_writable_by_others_is_not_read(cache):
    build()
    entry = entries(cache)[0]
    os.chmod(entry, 0o666)
    with pytest.warns(CacheWarning, match="writable by other users"):
        assert not build().hit


def test_an_entry_that_is_a_symlink_is_not_read(cache, tmp_path):
    build()
    entry = entries(cache)[0]
    elsewhere = tmp_path / "elsewhere.bin"
    elsewhere.write_bytes(entry.read_bytes())
    entry.unlink()
    entry.symlink_to(elsewhere)
    with pytest.warns(CacheWarning, match="symlink"):
        assert not build().hit


def test_a_cache_folder_writable_by_others_is_not_used(cache):
    cache.mkdir(parents=True, mode=0o700)
    os.chmod(cache, 0o777)
    with pytest.warns(CacheWarning, match="writable by other users"):
        made = build()
    assert not made.hit and not entries(cache)
    assert final_x(made) == final_x(build())


def test_switched_off_it_writes_nothing(cache, monkeypatch):
    monkeypatch.setenv(cc.ENV, "0")
    assert not build().hit and not build().hit
    assert not cache.exists()


def test_a_diagram_that_does_not_load_is_an_error_not_a_cache_entry(cache, tmp_path):
    (tmp_path / "main.yaml").write_text(MAIN.replace("Subsystem", "Subsytem"))
    with pytest.raises(Exception, match="Subsytem"):
        build()
    assert not cache.exists() or not entries(cache)


def imports_of_two_runs(tmp_path: Path, roots: tuple[str, ...], modules: tuple[str, ...]) -> list[list[str]]:
    """The default command on main.yaml run twice in fresh processes (the second a cache hit):
    for each run, the imported modules under `roots` or named in `modules`."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    script = ("import sys, json; from blockrun.engine.app.cli import main; code = main(sys.argv[3:]); "
              "roots, names = json.loads(sys.argv[1]), json.loads(sys.argv[2]); "
              "print('MODULES', json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in roots "
              "or m in names))); sys.exit(code)")
    argv = [sys.executable, "-c", script, json.dumps(roots), json.dumps(modules), "main.yaml", "--out", "o", "--quiet"]
    found = []
    for _ in range(2):
        run = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stderr
        found.append(json.loads(run.stdout.split("MODULES ", 1)[1]))
    return found


def test_a_cache_hit_imports_no_yaml_networkx_or_compiler(cache, tmp_path):
    """The default command, run twice: the second run (a hit) loads none of what compiling needs."""
    first, second = imports_of_two_runs(
        tmp_path, ("yaml", "networkx", "pandas", "pyarrow", "matplotlib", "jsonschema", "ruamel", "numba"),
        ("blockrun.engine.plan.compiler", "blockrun.engine.format.diagram"))
    assert "yaml" in first  # the first run loads the YAML ...
    assert second == []     # ... the second does not need to


def test_a_diagram_with_an_fmu_block_is_never_stored(cache, tmp_path, fmu_of):
    """The FMU block declares not_cached: its plan holds a loaded FMU and depends on the .fmu
    file, which the key does not cover. The run still works and leaves no entry."""
    fmu = fmu_of("""\
        blockrun: 1
        name: scale
        params: {k: 2.0}
        blocks:
          u: {type: Inport}
          y: {type: Gain, gain: k, inputs: [u]}
          out: {type: Outport, inputs: [y]}
        record: {out: y}
        """, "scale")
    (tmp_path / "withfmu.yaml").write_text(textwrap.dedent(f"""\
        blockrun: 1
        simulation: {{t_end: 0.01, dt: 0.001}}
        blocks:
          c: {{type: Constant, value: 1.5}}
          f: {{type: FMU, path: '{fmu}', inputs: [c]}}
        record: {{y: f.out}}
        """))
    assert main(["withfmu.yaml", "--out", "o", "--quiet"]) == 0
    assert main(["withfmu.yaml", "--out", "o2", "--quiet"]) == 0
    assert not cache.exists() or entries(cache) == []
    last = (tmp_path / "o2" / "signals.csv").read_text().splitlines()[-1]
    assert last.split(",")[-1] == "3.0"


# -- the C code (--backend c and auto) -----------------------------------------------------------------


def _no_c_generator(*args, **kwargs):
    raise AssertionError("the C generator ran on a cache hit")


@pytest.mark.parametrize("backend", ["auto", "c"])
def test_a_hit_with_c_generates_no_c_and_writes_the_same_signals(cache, tmp_path, monkeypatch, backend):
    monkeypatch.delenv("BLOCKRUN_BACKEND")  # auto: the default
    argv = [] if backend == "auto" else ["--backend", "c"]
    assert main(["main.yaml", "--out", "a", "--quiet", *argv]) == 0
    from blockrun.engine.plan import ccode
    monkeypatch.setattr(ccode, "generate_c", _no_c_generator)
    assert main(["main.yaml", "--out", "b", "--quiet", *argv]) == 0
    assert (tmp_path / "a" / "signals.csv").read_bytes() == (tmp_path / "b" / "signals.csv").read_bytes()
    assert json.loads((tmp_path / "b" / "run.json").read_text())["backend"] == "c"
    assert main(["main.yaml", "--out", "f", "--quiet", "--backend", "fused"]) == 0  # an entry of its own
    assert (tmp_path / "f" / "signals.csv").read_bytes() == (tmp_path / "b" / "signals.csv").read_bytes()
    assert len(entries(cache)) == 2


def test_a_hit_knows_a_plan_has_no_c_code(cache, tmp_path, monkeypatch):
    """auto on a diagram with a block without C code: the entry says so (and keeps the fused
    code), so the hit neither tries the C generator nor builds anything."""
    from blockrun.engine.model import registry
    monkeypatch.setattr(registry.get("Gain"), "not_traced", "a test's declaration")
    first = cc.compiled("main.yaml", {}, OPTIONS, fused=True, c=True)
    from blockrun.engine.plan import ccode
    monkeypatch.setattr(ccode, "generate_c", _no_c_generator)
    second = cc.compiled("main.yaml", {}, OPTIONS, fused=True, c=True)
    assert (first.hit, second.hit) == (False, True)
    assert isinstance(second.c, str) and "osc.acc (Gain: a test's declaration)" in second.c
    assert second.code is not None and final_x(second) == final_x(first)


def test_c_source_that_does_not_match_its_hash_is_a_miss(cache):
    cc.compiled("main.yaml", {}, OPTIONS, fused=False, c=True)

    def plant(e):
        e["c"]["fields"]["source"] += "\n/* changed */\n"
    rewrite(entries(cache)[0], plant)
    again = cc.compiled("main.yaml", {}, OPTIONS, fused=False, c=True)
    assert not again.hit and "changed" not in again.c.source


def test_a_c_hit_imports_no_c_generator(cache, tmp_path, monkeypatch):
    """The default command (auto: C) run twice: the second run (a hit) imports neither the C
    generator nor its translator (engine/plan/ccode.py, cexpr.py), nor the compiler and YAML."""
    monkeypatch.delenv("BLOCKRUN_BACKEND")
    first, second = imports_of_two_runs(tmp_path, ("yaml",), (
        "blockrun.engine.plan.ccode", "blockrun.engine.plan.cexpr", "blockrun.engine.plan.compiler",
        "blockrun.engine.format.diagram"))
    assert "blockrun.engine.plan.cexpr" in first  # the first run generates the C ...
    assert second == [], second                   # ... the second does not
    assert json.loads((tmp_path / "o" / "run.json").read_text())["backend"] == "c"


def _no_numba_generator(*args, **kwargs):
    raise AssertionError("the numba generator ran on a cache hit")


def test_a_numba_hit_generates_no_numba_code_and_writes_the_same_signals(cache, tmp_path, monkeypatch):
    assert main(["main.yaml", "--out", "a", "--quiet", "--backend", "numba"]) == 0
    from blockrun.engine.backends import numbagen
    monkeypatch.setattr(numbagen.NumbaGenerator, "generate_module", _no_numba_generator)
    assert main(["main.yaml", "--out", "b", "--quiet", "--backend", "numba"]) == 0
    assert (tmp_path / "a" / "signals.csv").read_bytes() == (tmp_path / "b" / "signals.csv").read_bytes()
    assert json.loads((tmp_path / "b" / "run.json").read_text())["backend"] == "numba"
    assert main(["main.yaml", "--out", "f", "--quiet", "--backend", "fused"]) == 0  # an entry of its own
    assert (tmp_path / "f" / "signals.csv").read_bytes() == (tmp_path / "b" / "signals.csv").read_bytes()
    assert len(entries(cache)) == 2


def test_numba_source_that_does_not_match_its_hash_is_a_miss(cache):
    first = cc.compiled("main.yaml", {}, OPTIONS, fused=False, numba=True)
    assert first.numba is not None and "def run_chunk" in first.numba.source

    def plant(e):
        e["numba"]["source"] += "\n# changed\n"
    rewrite(entries(cache)[0], plant)
    again = cc.compiled("main.yaml", {}, OPTIONS, fused=False, numba=True)
    assert not again.hit and "changed" not in again.numba.source
    assert cc.compiled("main.yaml", {}, OPTIONS, fused=False, numba=True).hit  # rewritten whole


def test_a_plan_without_numba_code_keeps_no_numba_source_and_the_run_says_why(cache, tmp_path, monkeypatch, capsys):
    from blockrun.engine.model import registry
    monkeypatch.setattr(registry.get("Gain"), "not_traced", "a test's declaration")
    made = cc.compiled("main.yaml", {}, OPTIONS, fused=False, numba=True)
    assert made.numba is None
    assert main(["main.yaml", "--out", "n", "--quiet", "--backend", "numba"]) == 2
    assert "no generated code for osc.acc" in capsys.readouterr().err


def test_a_plan_read_back_loads_each_block_when_first_asked_and_runs_the_same():
    """A pickled plan keeps each node's block and bound params as pickles of their own
    (engine/plan/plan.py `Node`): read back, a node has neither until asked; then they equal
    the originals, and the plan runs as the original does."""
    import numpy as np
    from blockrun.engine import FusedSimulation, compile, load
    plan = compile(load(ROOT / "diagrams" / "quad_fl_sensors.yaml"), t_end=0.05)
    back = pickle.loads(pickle.dumps(plan, protocol=pickle.HIGHEST_PROTOCOL))
    assert all("block" not in vars(nd) and "p" not in vars(nd) for nd in back.nodes)
    assert back.seeds == plan.seeds == {"imu": (0,), "gps": (1,), "baro": (2,), "mag": (3,)}
    quad = next(nd for nd in back.nodes if nd.path == "quad")
    original = next(nd for nd in plan.nodes if nd.path == "quad")
    assert type(quad.block) is type(original.block) and quad.block.params == original.block.params
    np.testing.assert_array_equal(quad.p.m, original.p.m)
    assert "block" in vars(quad) and "p" in vars(quad)  # read once, then an attribute like any other
    again = pickle.loads(pickle.dumps(back))           # a plan read back pickles again, read or not
    runs = [FusedSimulation(p) for p in (plan, back, again)]
    for sim in runs:
        sim.run()
    for sim in runs[1:]:
        np.testing.assert_array_equal(sim.get_state().x, runs[0].get_state().x)
    with pytest.raises(AttributeError):
        quad.no_such_field


@pytest.mark.parametrize("path", sorted((ROOT / "diagrams").glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_diagram_can_be_kept_in_the_compile_cache(path):
    """A plan that does not pickle is silently not kept (compilecache._store): every shipped
    diagram's does, the Expression block's parsed expression included."""
    from blockrun.engine import compile, load
    plan = compile(load(path), t_end=0.01)
    back = pickle.loads(pickle.dumps(plan, protocol=pickle.HIGHEST_PROTOCOL))
    assert [(nd.path, type(nd.block)) for nd in back.nodes] == [(nd.path, type(nd.block)) for nd in plan.nodes]
