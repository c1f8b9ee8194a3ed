"""The C backend (the fused scalar code translated to C, built by the system compiler) against
the fused backend: the same rows bit for bit on every shipped diagram it can run, the same
embedding API, a private cache keyed by content, and blocks without C code named."""
from __future__ import annotations

import ctypes
import os
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import compile, load
from blockrun.engine.backends.c_backend import CSimulation, compile_c
from blockrun.engine.backends.cachedir import CacheWarning
from blockrun.engine.backends.ccompile import build_shared
from blockrun.engine.backends.fused import FusedSimulation
from blockrun.engine.backends.numba_backend import BackendUnavailable
from blockrun.engine.plan import cexpr
from blockrun.engine.plan.ccode import generate_c

ROOT = Path(__file__).resolve().parents[2]
DIAGRAMS = ROOT / "diagrams"
@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("c-cache")


def _same(a, b) -> None:
    assert np.array_equal(a.time, b.time)
    assert np.array_equal(a.table(), b.table(), equal_nan=True)


@pytest.mark.parametrize("path", sorted(DIAGRAMS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_diagram_gives_the_fused_rows_bit_for_bit(path, cache):
    plan = compile(load(path))
    fused, c = FusedSimulation(plan), CSimulation(plan, cache_dir=cache)
    _same(fused.run(), c.run())
    assert c.k == fused.k and np.array_equal(c.x, fused.x)


def test_chunk_boundaries_record_every_and_snapshots(cache):
    plan = compile(load(DIAGRAMS / "sampled_pi.yaml"))
    fused, c = FusedSimulation(plan), CSimulation(plan, cache_dir=cache)
    c.CHUNK = 37
    for sim in (fused, c):
        sim.step(5)
    snap = c.snapshot()
    _same(fused.run(1.3, record_every=7), c.run(1.3, record_every=7))
    c.restore(snap)
    assert c.k == 5
    again = c.run(1.3, record_every=7)
    c.restore(snap)
    _same(again, c.run(1.3, record_every=7))
    state = c.get_state()
    other = CSimulation(plan, cache_dir=cache)
    other.set_state(state)
    _same(c.run(), other.run())


def test_host_inputs_bools_and_outputs(diagram_text, cache):
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {t_end: 1.0, dt: 0.01}
    blocks:
      gate: {type: Inport, value: 1.0, dtype: bool}
      u:    {type: Inport, value: 0.5}
      s:    {type: Sine, frequency: 1.3}
      zoh:  {type: ZeroOrderHold, sample_time: 0.05, inputs: [s]}
      c:    {type: Compare, op: ">", constant: 0.2, inputs: [zoh]}
      both: {type: Logic, op: and, inputs: [c, gate]}
      sw:   {type: Switch, inputs: [u, both, low]}
      low:  {type: Constant, value: -1.0}
      x:    {type: Integrator, inputs: [sw]}
      flag: {type: Outport, inputs: [both]}
      y:    {type: Outport, inputs: [x]}
    record: {x: x, sw: sw, both: both}
    """))
    fused, c = FusedSimulation(plan), CSimulation(plan, cache_dir=cache)
    _same(fused.run(0.5), c.run(0.5))
    for sim in (fused, c):
        sim.set_input("gate", False)
        sim.set_input("u", 2.0)
    _same(fused.run(), c.run())
    assert c.output("flag").dtype == np.bool_ and c.output("flag") == fused.output("flag")
    assert c.output("y") == fused.output("y")


def test_the_library_is_cached_by_content_in_a_private_folder(cache, diagram_text):
    plan = compile(load(DIAGRAMS / "mass_spring.yaml"))
    lib = compile_c(plan, cache)
    files = sorted(p.name for p in cache.iterdir() if p.name.startswith("br_"))
    so = [cache / f for f in files if f.endswith(".so")]
    assert so and all(f"{f[:-3]}.c" in files for f in map(lambda p: p.name, so))
    assert (os.stat(cache).st_mode & 0o777) == 0o700
    before = {p: p.stat().st_mtime_ns for p in so}
    assert compile_c(plan, cache).lib is lib.lib  # built once per process
    assert {p: p.stat().st_mtime_ns for p in so} == before


def test_a_library_file_others_can_write_is_not_loaded(tmp_path, diagram_text):
    folder = tmp_path / "c"
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {t_end: 0.1, dt: 0.01}
    blocks:
      s: {type: Sine, frequency: 2.7}
      x: {type: Integrator, inputs: [s]}
    record: {x: x}
    """))
    CSimulation(plan, cache_dir=folder)
    (so,) = folder.glob("*.so")
    so.unlink()  # a new file: this process has the old one mapped (rewriting it in place would crash it)
    so.write_bytes(b"not a library")
    os.chmod(so, 0o666)
    from blockrun.engine.backends import clibrary
    clibrary._LIBS.clear()
    with pytest.warns(CacheWarning, match="writable by other users"):
        sim = CSimulation(plan, cache_dir=folder)
    _same(FusedSimulation(plan).run(), sim.run())


def test_a_fault_is_located_by_the_interpreter(diagram_text, cache):
    from blockrun.engine import SimulationFault
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {t_end: 1.0, dt: 0.01}
    blocks:
      r: {type: Ramp, slope: -1.0, start: 0.5}
      q: {type: Sqrt, inputs: [r]}
      x: {type: Integrator, inputs: [q]}
    record: {q: q}
    """))
    errors = []
    for sim in (FusedSimulation(plan), CSimulation(plan, cache_dir=cache)):
        with pytest.raises(SimulationFault) as info:
            sim.run()
        errors.append((str(info.value), sim.k))
    assert errors[0] == errors[1]


def test_the_c_source_names_each_block():
    code = generate_c(compile(load(DIAGRAMS / "quad_fl.yaml")))
    assert "/* quad (QuadcopterDynamics) */" in code.source and "br_run_chunk" in code.source


# -- Python's arithmetic in C (cexpr) -----------------------------------------------------------------

EXPRESSIONS = ["a // b", "a % b", "int(a) // int(b)", "int(a) % int(b)", "float(int(a * 3.7))",
               "(a if a < b else b) ** 3", "abs(a) ** 0.5", "(a < b < 2.0) and (b != a)",
               "(1.5, 2.5, a, b,)[(0 if a < 0.0 else (1 if a < 1.0 else 2))]", "math.atan2(a, b) - math.fmod(a, b)",
               "abs(int(a) - int(b) * 2)", "(a != a) or math.isfinite(b)", "round(a) + round(b / 0.5)",
               "float(((int(abs(a)) + 18446744073709551557) & 18446744073709551615) >> 3)"]
VALUES = [(-7.5, 2.0), (7.5, -2.0), (2.5, 3.25), (-0.5, 1.75), (-6.0, 3.0), (5.25, -1.75), (-9.0, 4.25), (-0.0, 1.5), (3.0, -1.0), (1e15, 3.0), (2.5e-310, -3.0)]


def test_python_arithmetic_is_kept_in_c(tmp_path):
    functions = []
    for i, text in enumerate(EXPRESSIONS):
        types = cexpr.Types({"a": "f", "b": "f"})
        c, kind = cexpr.expression(text, types)
        functions.append(f"double f{i}(double a, double b) {{ return (double)({c}); }}")
    src = tmp_path / "e.c"
    src.write_text("#include <math.h>\n#include <stdint.h>\n#include <stdbool.h>\n" + cexpr.PRELUDE
                   + "\n".join(functions) + "\n")
    build_shared([src], tmp_path / "e.so")
    lib = ctypes.CDLL(str(tmp_path / "e.so"))
    import math  # noqa: F401  (the expressions' math)
    for i, text in enumerate(EXPRESSIONS):
        f = getattr(lib, f"f{i}")
        f.argtypes, f.restype = [ctypes.c_double] * 2, ctypes.c_double
        for a, b in VALUES:
            want = float(eval(text, {"math": math, "a": a, "b": b}))  # our own test expressions
            got = f(a, b)
            assert got == want and math.copysign(1, got) == math.copysign(1, want), (text, a, b, got, want)


def test_the_public_face_names_the_c_backend():
    import blockrun.engine as engine
    assert engine.CSimulation is CSimulation


def test_without_a_c_compiler_the_backend_and_the_export_say_so(monkeypatch, tmp_path, capfd):
    from blockrun.engine.app.cli import main
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    plan = compile(load(DIAGRAMS / "mass_spring.yaml"), t_end=0.5)
    with pytest.raises(BackendUnavailable, match="no C compiler: .*no-such-cc.* is not on PATH"):
        CSimulation(plan, cache_dir=tmp_path / "c")
    assert main(["export", "fmu", str(DIAGRAMS / "mass_spring.yaml"), "-o", str(tmp_path / "m.fmu")]) == 2
    err = capfd.readouterr().err
    assert "cannot build an FMU: no C compiler" in err and "hint: install a C compiler" in err


def test_the_noise_draw_in_c_is_the_python_draw_bit_for_bit(tmp_path):
    """br_gaussian (the scalar code's _gaussian translated, uint64 counters) against
    engine/model/noise.py's numpy definition, on counters from 0 to near 2**64."""
    from blockrun.engine.model.noise import normal_of_counters
    from blockrun.engine.plan.ccode import gaussian_c
    src = tmp_path / "g.c"
    src.write_text("#include <math.h>\n#include <stdint.h>\n#include <stdbool.h>\n" + cexpr.PRELUDE + gaussian_c()
                   + "\ndouble draw(uint64_t s, uint64_t j, uint64_t e) { return br_gaussian(s, j, e); }\n")
    build_shared([src], tmp_path / "g.so")
    draw = ctypes.CDLL(str(tmp_path / "g.so")).draw
    draw.argtypes, draw.restype = [ctypes.c_uint64] * 3, ctypes.c_double
    rng = np.random.default_rng(7)
    counters = np.concatenate([rng.integers(0, 2**63, (2000, 3), dtype=np.uint64) * np.uint64(2)
                               + rng.integers(0, 2, (2000, 3), dtype=np.uint64),
                               np.array([[0, 0, 0], [2**53 - 1, 25000, 7], [2**64 - 1, 2**64 - 1, 2**64 - 1]],
                                        dtype=np.uint64)])
    want = normal_of_counters(counters[:, 0], counters[:, 1], counters[:, 2])
    got = np.array([draw(int(s), int(j), int(e)) for s, j, e in counters])
    assert np.array_equal(got, want)
    assert 0.9 < float(np.std(got)) < 1.1
