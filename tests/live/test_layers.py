"""The live apps are an app layer: the engine core never imports blockrun.engine.app.live (only the
command line does, lazily), and importing the engine does not import the server stack."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ENGINE = Path(__file__).resolve().parents[2] / "engine"


def test_no_engine_module_but_the_cli_imports_the_live_package():
    pattern = re.compile(r"^\s*(from\s+(\.live|blockrun\.engine\.live)\b|import\s+blockrun\.engine\.live)", re.M)
    offenders = [p.name for p in ENGINE.glob("*.py") if p.name != "cli.py" and pattern.search(p.read_text())]
    assert offenders == []


def test_running_a_diagram_does_not_load_the_server_stack():
    code = ("import sys; from blockrun.engine.app.cli import main; "
            "main(['validate', 'diagrams/mass_spring.yaml']); "
            "print(sorted(m for m in ('starlette', 'uvicorn', 'websockets', 'blockrun.engine.app.live') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ENGINE.parent, timeout=60)
    assert out.stdout.strip().endswith("[]"), out.stdout + out.stderr
