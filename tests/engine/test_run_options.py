"""The runner takes a `RunOptions` (a frozen, checked dataclass), not argparse's Namespace:
the command line builds one from its arguments, and a program can build one itself."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from blockrun.engine import compile, load
from blockrun.engine.app.cli import run_options
from blockrun.engine.app.cliparser import build_parser
from blockrun.engine.app.runner import run_single
from blockrun.engine.app.runoptions import RunOptions

ROOT = Path(__file__).resolve().parents[2]
MASS = str(ROOT / "diagrams" / "mass_spring.yaml")


def test_run_options_are_frozen_and_checked() -> None:
    opts = RunOptions(diagram=MASS)
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.backend = "numba"  # type: ignore[misc]
    with pytest.raises(ValueError, match="RunOptions.backend must be one of auto, fused, numba, c, interpreted, got 'jax'"):
        RunOptions(diagram=MASS, backend="jax")
    with pytest.raises(ValueError, match="record_every must be a whole number >= 1, got 0"):
        RunOptions(diagram=MASS, record_every=0)


def test_the_command_line_builds_them_from_its_arguments() -> None:
    args = build_parser().parse_args(["run", MASS, "--backend", "interpreted", "--record-every", "5",
                                      "--on-fault", "warn", "--quiet", "--monte-carlo", "3"])
    opts = run_options(args, {"draws": 3})
    assert opts == RunOptions(diagram=MASS, backend="interpreted", record_every=5, on_fault="warn", quiet=True,
                              keep_traces=False, monte_carlo={"draws": 3})
    assert run_options(build_parser().parse_args(["run", MASS])) == RunOptions(diagram=MASS)


def test_a_program_runs_into_a_folder_with_options_of_its_own(tmp_path: Path, capsys) -> None:
    d = load(MASS)
    plan = compile(d, t_end=0.1)
    out = tmp_path / "ms"
    assert run_single(RunOptions(diagram=MASS, format="npz", record_every=10, quiet=True), d, plan, out) == 0
    info = json.loads((out / "run.json").read_text())
    assert (info["format"], info["record_every"], info["backend"], info["rows"]) == ("npz", 10, "fused", 11)
    assert (out / "signals.npz").is_file() and capsys.readouterr().out == ""
