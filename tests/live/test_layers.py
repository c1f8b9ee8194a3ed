"""The live apps are an app layer: the engine core never imports blockrun.engine.app.live (only the
command line does, lazily), and importing the engine does not import the server stack."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ENGINE = Path(__file__).resolve().parents[2] / "engine"
LIVE = ENGINE / "app" / "live"


def test_no_engine_module_but_the_cli_imports_the_live_package():
    # the layers below app cannot import it at all (tests/engine/test_layers.py); within app,
    # only the command line does, inside the commands that serve a page
    pattern = re.compile(r"^\s*(from\s+\.+(app\.)?live\b|from\s+blockrun\.engine\.app\.live\b"
                         r"|import\s+blockrun\.engine\.app\.live\b)", re.M)
    modules = [p for p in ENGINE.rglob("*.py") if LIVE not in p.parents]
    assert len(modules) > 50                     # the scan sees the engine's modules
    offenders = sorted(str(p.relative_to(ENGINE)) for p in modules
                       if p.name != "cli.py" and pattern.search(p.read_text()))
    assert offenders == []
    assert pattern.search((ENGINE / "app" / "cli.py").read_text())   # and it does see the CLI's


def test_running_a_diagram_does_not_load_the_server_stack():
    code = ("import sys; from blockrun.engine.app.cli import main; "
            "main(['validate', 'diagrams/mass_spring.yaml']); "
            "print(sorted(m for m in ('starlette', 'uvicorn', 'websockets', 'blockrun.engine.app.live') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ENGINE.parent, timeout=60)
    assert out.stdout.strip().endswith("[]"), out.stdout + out.stderr
