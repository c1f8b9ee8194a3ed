"""A third-party package's blocks arrive through the ``blockrun.blocks`` entry-point group.

The package is the one docs/extending.md walks through, taken from the page as written (its
``# path`` code blocks): its files go into a temporary folder, its entry point is put beside
the installed ones by replacing `importlib.metadata.entry_points` (installing a package would
be slow), and then the registry, a diagram, ``blockrun blocks`` and the package's own tests
must all see its block.
"""
from __future__ import annotations

import importlib.util
import re
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import Simulation, compile, load_text
from blockrun.engine.app import docgen
from blockrun.engine.app.cli import main
from blockrun.engine.model import registry

ROOT = Path(__file__).resolve().parents[2]
GUIDE = ROOT / "docs" / "extending.md"


def guide_files() -> dict[str, str]:
    """The files of the walkthrough: code blocks of docs/extending.md whose first line is
    ``# <path>``, by path."""
    blocks = re.findall(r"^```(?:py|toml)\n# (\S+)\n(.*?)^```", GUIDE.read_text(), re.S | re.M)
    return {path: text for path, text in blocks}


def entry_point(pyproject: str) -> tuple[str, str]:
    """(name, module) of the package's one ``blockrun.blocks`` entry point."""
    table = pyproject.split('[project.entry-points."blockrun.blocks"]', 1)[1]
    name, module = re.search(r'^(\w+)\s*=\s*"([\w.]+)"', table, re.M).groups()
    return name, module


@pytest.fixture
def acme(tmp_path, monkeypatch):
    """The guide's package, importable and listed in the entry-point group; the registry as it
    was (and the package's modules forgotten) afterwards."""
    registry.all_types()  # the installed blocks registered first (their modules are imported only once)
    files = guide_files()
    assert {"pyproject.toml", "acme_blocks/__init__.py", "tests/test_acme_blocks.py"} <= set(files)
    for path, text in files.items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text(text)
    name, module = entry_point(files["pyproject.toml"])
    ours = metadata.EntryPoint(name=name, value=module, group="blockrun.blocks")
    installed = metadata.entry_points

    def entry_points(**selection):
        found = installed(**selection)
        return [*found, ours] if selection.get("group") == "blockrun.blocks" else found

    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(metadata, "entry_points", entry_points)  # what the registry looks the group up in
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))  # restored afterwards
    monkeypatch.setattr(registry, "_loaded", False)                        # look the group up again
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))          # numba's cache
    yield tmp_path
    for mod in [m for m in sys.modules if m == module or m.startswith(module + ".") or m == "test_acme_blocks"]:
        del sys.modules[mod]


def test_the_entry_point_block_is_registered_beside_the_library(acme):
    cls = registry.get("SoftClip")
    assert cls is not None and cls.__module__ == "acme_blocks"
    assert registry.get("Gain") is not None and registry.get("Inport") is not None   # the library stays
    assert "SoftClip" in registry.all_types()
    assert all(c is not cls for classes in docgen.families().values() for c in classes)  # core pages only


def test_a_diagram_uses_the_entry_point_block(acme):
    rec = Simulation(compile(load_text("""
blockrun: 1
simulation: {t_end: 0.002, dt: 0.001}
blocks:
  c: {type: Constant, value: [0.0, 2.0]}
  clip: {type: SoftClip, limit: 2.0, inputs: [c]}
record: {clip: clip}
""", "<acme>"))).run()
    np.testing.assert_array_equal(rec["clip"][-1], [0.0, 2.0 * np.tanh(1.0)])


def test_blockrun_blocks_describes_it(acme, capsys):
    assert main(["blocks", "SoftClip"]) == 0
    out = capsys.readouterr().out
    assert "Smooth saturation" in out and "limit: number or vector (or expression) = 1.0 (> 0 and finite)" in out
    assert main(["blocks"]) == 0
    assert re.search(r"^acme:\n  SoftClip ", capsys.readouterr().out, re.M)


def test_the_packages_own_tests_pass(acme):
    """The guide's test file, run as the package's author runs it: its backend check included."""
    tests = _load(acme / "tests" / "test_acme_blocks.py")
    names = [n for n in vars(tests) if n.startswith("test_")]
    assert names == ["test_soft_clip_against_hand_computed_values",
                     "test_soft_clip_refuses_a_limit_that_is_not_positive",
                     "test_soft_clip_runs_alike_on_every_backend"]
    for n in names:
        getattr(tests, n)()


def _load(path: Path):
    spec = importlib.util.spec_from_file_location("test_acme_blocks", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["test_acme_blocks"] = module
    spec.loader.exec_module(module)
    return module
