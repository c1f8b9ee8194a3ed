"""What the ``blockrun`` command imports and sets before numpy loads: one OpenBLAS thread unless
the user chose (cli.one_blas_thread), no importlib.metadata and no pydantic on a cached run (the
plan's blocks are read back only when asked for: engine/plan/plan.py `Node`), and versions read
from dist-info folder names equal to importlib.metadata's."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from blockrun.engine.app import runinfo
from blockrun.engine.base.version import __version__

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json, os, sys
from blockrun.engine.app.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "blas": os.environ.get("OPENBLAS_NUM_THREADS"),
                  "modules": sorted(m for m in ("importlib.metadata", "yaml", "networkx", "email", "pydantic",
                                                "blockrun.engine.plan.codegen", "blockrun.engine.backends.numbagen")
                                    if m in sys.modules)}))
"""


def _probe(tmp_path: Path, env: dict[str, str], backend: str = "fused") -> dict:
    args = [sys.executable, "-c", PROBE, "diagrams/quad_fl.yaml", "--t-end", "0.002", "--quiet",
            "--out", str(tmp_path / "out"), "--backend", backend]
    base = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")}
    cache = {"XDG_CACHE_HOME": str(tmp_path / "cache"), "BLOCKRUN_COMPILE_CACHE": "1"}  # conftest turns it off
    done = subprocess.run(args, cwd=ROOT, env={**base, **cache, **env},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_command_runs_numpy_on_one_blas_thread_and_a_cached_run_skips_metadata(tmp_path):
    first = _probe(tmp_path, {})
    assert first["code"] == 0 and first["blas"] == "1"
    again = _probe(tmp_path, {})  # the compile cache's entry: no YAML, networkx, importlib.metadata, pydantic
    assert again["modules"] == ["blockrun.engine.plan.codegen"], again  # (the cached fused code is a FusedCode)
    _probe(tmp_path, {}, "c")
    cached_c = _probe(tmp_path, {}, "c")  # and the C run generates nothing: no code generators
    assert cached_c["modules"] == [], cached_c
    described = json.loads((tmp_path / "out" / "run.json").read_text())
    assert described["versions"]["blockrun"] == __version__ == metadata.version("blockrun")
    assert described["versions"]["numpy"] == metadata.version("numpy")


@pytest.mark.parametrize("var", ["OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"])
def test_a_thread_count_the_user_set_is_kept(tmp_path, var):
    seen = _probe(tmp_path, {var: "2"})
    assert seen["blas"] == ("2" if var == "OPENBLAS_NUM_THREADS" else None)


@pytest.mark.parametrize("dist", ["blockrun", "numpy", "networkx", "pydantic", "PyYAML", "pyyaml", "typing-extensions",
                                  "typing_extensions", "pip"])
def test_versions_read_from_folder_names_equal_importlib_metadata(dist):
    assert runinfo.version(dist) == metadata.version(dist)


def test_an_unknown_distribution_is_unknown():
    assert runinfo.version("no-such-distribution-here") == "unknown"


def test_an_egg_info_or_two_candidates_ask_importlib_metadata(tmp_path, monkeypatch):
    (tmp_path / "acme_thing-1.0.dist-info").mkdir()
    (tmp_path / "acme_thing-2.0.dist-info").mkdir()
    (tmp_path / "other.egg-info").mkdir()
    monkeypatch.setattr(sys, "path", [str(tmp_path), *sys.path])
    monkeypatch.setattr(runinfo, "_listings", {})
    asked = []
    monkeypatch.setattr(metadata, "version", lambda d: asked.append(d) or "9")
    assert runinfo.version("Acme.Thing") == "9" and runinfo.version("other") == "9"
    assert asked == ["Acme.Thing", "other"]
    (tmp_path / "acme_thing-2.0.dist-info").rmdir()
    monkeypatch.setattr(runinfo, "_listings", {})
    assert runinfo.version("acme-thing") == "1.0"
