"""Shared test helpers."""
from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: A noisy batch for the compiled backends (numba, C): per-instance gains (float params), seeds
#: (integers) and a comparison constant (a bool result per instance), `NOISY_INSTANCES` of it.
NOISY_BATCH = textwrap.dedent("""\
    blockrun: 1
    name: noisy_batch
    params: {k: 1.0}
    simulation: {t_end: 0.3, dt: 1.0e-3, solver: rk4}
    blocks:
      s:    {type: Sine, amplitude: 1.0, frequency: 2.0}
      g:    {type: Gain, gain: k, inputs: [s]}
      v:    {type: Mux, n: 3, inputs: [g, s, g]}
      sens: {type: AttitudeSensor, noise_std: 0.01, seed: 1, inputs: [v]}
      pick: {type: Demux, n: 3, inputs: [sens]}
      c:    {type: Compare, op: ">", constant: 0.1, inputs: [pick.out1]}
      sw:   {type: Switch, inputs: [pick.out2, c, g]}
      x:    {type: Integrator, initial: 0.5, inputs: [sw]}
    record: {x: x, m: sens, c: c}
    """)
NOISY_INSTANCES = [{"k": 0.5 + 0.25 * i, "sens.seed": 7 * i, "c.constant": 0.1 * (i % 3)} for i in range(5)]


@pytest.fixture(scope="module")
def noisy():
    """`NOISY_BATCH` loaded."""
    from blockrun.engine.format.diagram import load_text
    return load_text(NOISY_BATCH, "noisy.yaml")


@pytest.fixture
def diagram_text():
    """Load a diagram from dedented YAML text (subsystem paths relative to tmp dirs given)."""
    from blockrun.engine import load_text

    def make(text: str, base_dir: Path | None = None):
        return load_text(textwrap.dedent(text), "<test>", base_dir=base_dir)
    return make


@pytest.fixture
def run_text(diagram_text):
    """Compile and run YAML text; returns (plan, recording)."""
    from blockrun.engine import Simulation, compile

    def run(text: str, **kw):
        plan = compile(diagram_text(text), **kw)
        return plan, Simulation(plan).run()
    return run


@pytest.fixture(scope="session")
def fmu_of(tmp_path_factory):
    """Export a diagram (dedented YAML text) with `blockrun export fmu`, once per text; returns
    the .fmu path (the FMU block's tests: tests/fmi/test_fmu_block*.py, tests/blocks/test_fmu.py)."""
    import hashlib
    from blockrun.engine.app.cli import main
    folder = tmp_path_factory.mktemp("fmus")
    made: dict[str, Path] = {}

    def make(text: str, name: str = "model") -> Path:
        text = textwrap.dedent(text)
        if text not in made:
            stem = f"{name}_{hashlib.sha256(text.encode()).hexdigest()[:8]}"
            source = folder / f"{stem}.yaml"
            source.write_text(text)
            assert main(["export", "fmu", str(source), "-o", str(folder / f"{stem}.fmu"), "--quiet"]) == 0
            made[text] = folder / f"{stem}.fmu"
        return made[text]
    return make


@pytest.fixture(autouse=True)
def _no_compile_cache(monkeypatch):
    """Tests run without the compile cache (engine/backends/compilecache.py), so that one test's
    entry never stands in for another's build; tests/engine/test_compile_cache.py switches it on.
    BLOCKRUN_TEST_COMPILE_CACHE=1 runs them all with it on (run twice: the second run hits)."""
    monkeypatch.setenv("BLOCKRUN_COMPILE_CACHE", os.environ.get("BLOCKRUN_TEST_COMPILE_CACHE", "0"))


@pytest.fixture(autouse=True)
def _fused_backend_by_default(monkeypatch):
    """`blockrun run` runs on the fused backend in tests (BLOCKRUN_BACKEND=fused), so that the
    suite does not build a C library for every small CLI run; a test of the default (auto)
    opts in with ``monkeypatch.delenv("BLOCKRUN_BACKEND")``. BLOCKRUN_TEST_BACKEND=auto (or any
    backend) runs them all on that one."""
    monkeypatch.setenv("BLOCKRUN_BACKEND", os.environ.get("BLOCKRUN_TEST_BACKEND", "fused"))
