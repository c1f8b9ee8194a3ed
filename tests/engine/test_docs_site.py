"""The documentation site: the generated block pages are up to date, the nav lists every page,
and `mkdocs build --strict` passes (it needs the docs extra: pip install -e '.[docs]')."""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from blockrun.engine.app import docgen
from blockrun.engine.model import registry

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
MKDOCS_YML = ROOT / "mkdocs.yml"


class _MkdocsLoader(yaml.SafeLoader):
    """mkdocs.yml names a Python function with a '!!python/name:' tag; read it as a string."""


_MkdocsLoader.add_multi_constructor("tag:yaml.org,2002:python/name:", lambda loader, suffix, node: suffix)


def nav_pages(nav) -> list[str]:
    out = []
    for item in nav:
        if isinstance(item, str):
            out.append(item)
        else:
            for value in item.values():
                out += nav_pages(value) if isinstance(value, list) else [value]
    return out


def test_generated_block_pages_are_up_to_date():
    problems = docgen.stale(DOCS / "blocks", docgen.pages())
    assert not problems, "\n".join(problems) + "\nregenerate them: python -m blockrun.engine.app.docgen"


def test_block_pages_cover_every_core_block_once():
    pages = docgen.pages()
    assert set(pages) == {"index.md"} | {f"{fam}.md" for fam in docgen.families()}
    core = {n for n, c in registry.all_types().items() if c.__module__.startswith("blockrun.")}
    headed = [line[3:] for name, text in pages.items() if name != "index.md"
              for line in text.splitlines() if line.startswith("## ")]
    assert sorted(headed) == sorted(core)
    assert "## Gain\n\nMultiply by a constant" in pages["arithmetic.md"]
    assert "gain: number or vector (or expression) = 1.0" in pages["arithmetic.md"]
    assert "[`Gain`](arithmetic.md#gain)" in pages["index.md"]


def test_docgen_check_and_write(tmp_path, capsys):
    folder = tmp_path / "blocks"
    assert docgen.main([str(folder), "--check"]) == 1
    assert "index.md: missing" in capsys.readouterr().err
    assert docgen.main([str(folder)]) == 0
    assert docgen.main([str(folder), "--check"]) == 0
    (folder / "gone.md").write_text(docgen.HEADER + "\n\n# A family that was removed\n")
    (folder / "notes.md").write_text("# Hand-written: never touched\n")
    (folder / "arithmetic.md").write_text("edited by hand\n")
    capsys.readouterr()
    assert docgen.main([str(folder), "--check"]) == 1
    err = capsys.readouterr().err
    assert "arithmetic.md: out of date" in err and "gone.md: no such family any more" in err
    assert "notes.md" not in err
    assert docgen.main([str(folder)]) == 0
    assert not (folder / "gone.md").exists() and (folder / "notes.md").exists()
    assert docgen.main([str(folder), "--check"]) == 0


def test_nav_lists_every_page_and_only_existing_ones():
    config = yaml.load(MKDOCS_YML.read_text(), Loader=_MkdocsLoader)
    nav = nav_pages(config["nav"])
    assert nav[0] == "index.md"
    assert len(nav) == len(set(nav))
    pages = sorted(str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md"))
    assert sorted(nav) == pages
    for page in ("format.md", "plots.md", "semantics.md", "embedding.md", "quadcopter.md", "errors.md",
                 "benchmarks.md", "blocks/index.md"):
        assert page in nav


def test_docs_show_the_diagram_picture_and_the_quadcopter_plots():
    for figure in ("figures/quad_fl.svg", "figures/quad_fl/position.png", "figures/quad_fl/attitude.png",
                   "figures/quad_fl/rotor_speeds.png", "figures/quad_fl/voltages.png",
                   "figures/quad_fl/top_view.png", "figures/quad_fl/trajectory.png"):
        assert (DOCS / figure).is_file(), figure
        assert f"]({figure})" in (DOCS / "quadcopter.md").read_text(), figure
    assert "<svg" in (DOCS / "figures" / "quad_fl.svg").read_text()


def test_mkdocs_build_strict(tmp_path):
    missing = [m for m in ("mkdocs", "material") if importlib.util.find_spec(m) is None]
    if missing:
        pytest.fail(f"the docs site test needs {' and '.join(missing)}: install the docs extra, "
                    "pip install -e '.[docs]'")
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(MKDOCS_YML),
                        "--site-dir", str(site)], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "WARNING" not in r.stderr, r.stderr
    for page in ("index.html", "plots/index.html", "blocks/arithmetic/index.html", "errors/index.html",
                 "quadcopter/index.html", "figures/quad_fl.svg", "figures/quad_fl/trajectory.png"):
        assert (site / page).is_file(), page
    assert 'class="mermaid"' in (site / "plots" / "index.html").read_text()
