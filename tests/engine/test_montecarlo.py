"""Monte Carlo batches (#14 item 3): --monte-carlo N, --vary, --seed; reproducible draws that do not
depend on N, common random numbers across a --sweep grid, per-draw sensor seeds, located errors."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import DiagramError
from blockrun.engine.app.cli import main
from blockrun.engine.app.montecarlo import derived_seed, instances, parse_vary

NOISY = """
blockrun: 1
name: noisy
params: {w: 2.0, zeta: 0.1, k: 1.0}
simulation: {t_end: 0.5, dt: 1.0e-3}
blocks:
  x:    {type: Integrator, initial: 1.0, inputs: [v]}
  v:    {type: Integrator, initial: 0.0, inputs: [acc]}
  kx:   {type: Gain, gain: -k * w**2, inputs: [x]}
  kv:   {type: Gain, gain: -2*zeta*w, inputs: [v]}
  acc:  {type: Sum, signs: "++", inputs: [kx, kv]}
  p3:   {type: Mux, n: 3, inputs: [x, x, x]}
  sens: {type: AttitudeSensor, noise_std: 0.01, inputs: [p3]}
  xs:   {type: Demux, n: 3, inputs: [sens]}
record:
  x: x
  xm: xs.out1
metrics:
  lowest: min(x)
  noise_rms: rms(xm - x)
"""


@pytest.fixture
def noisy(tmp_path: Path) -> Path:
    path = tmp_path / "noisy.yaml"
    path.write_text(NOISY)
    return path


def _summary(folder: Path) -> list[dict[str, str]]:
    return list(csv.DictReader((folder / "summary.csv").open(newline="")))


def test_a_draw_does_not_depend_on_how_many_draws_are_made(noisy, tmp_path):
    args = ["run", str(noisy), "--vary", "w=normal(2, 0.1)", "--vary", "zeta=uniform(0.05, 0.2)", "--seed", "5",
            "--quiet"]
    assert main(args + ["--monte-carlo", "3", "--out", str(tmp_path / "a")]) == 0
    assert main(args + ["--monte-carlo", "5", "--out", str(tmp_path / "b")]) == 0
    a, b = _summary(tmp_path / "a"), _summary(tmp_path / "b")
    assert a == b[:3], "draws 0-2 are the same in a 3-draw and a 5-draw run, metrics included"
    assert len({r["w"] for r in b}) == 5 and len({r["sens.seed"] for r in b}) == 5
    info = json.loads((tmp_path / "b" / "run.json").read_text())
    assert info["monte_carlo"] == {"draws": 5, "seed": 5, "seeded_blocks": ["sens"],
                                   "vary": {"w": "normal(2, 0.1)", "zeta": "uniform(0.05, 0.2)"}}
    assert [float(r["noise_rms"]) for r in b] == pytest.approx([0.01] * 5, rel=0.1)  # 501 samples of std 0.01


def test_another_seed_gives_other_draws(noisy, tmp_path):
    common = ["run", str(noisy), "--monte-carlo", "2", "--vary", "w=normal(2, 0.1)", "--quiet"]
    assert main(common + ["--seed", "1", "--out", str(tmp_path / "s1")]) == 0
    assert main(common + ["--seed", "2", "--out", str(tmp_path / "s2")]) == 0
    assert {r["w"] for r in _summary(tmp_path / "s1")}.isdisjoint(r["w"] for r in _summary(tmp_path / "s2"))


def test_every_grid_point_gets_the_same_draws(noisy, tmp_path):
    assert main(["run", str(noisy), "--sweep", "k=1,2", "--monte-carlo", "3", "--vary", "w=normal(2, 0.1)",
                 "--out", str(tmp_path / "g"), "--quiet"]) == 0
    rows = _summary(tmp_path / "g")
    assert list(rows[0])[:4] == ["instance", "k", "w", "sens.seed"]
    assert [r["k"] for r in rows] == ["1", "1", "1", "2", "2", "2"]
    assert [(r["w"], r["sens.seed"]) for r in rows[:3]] == [(r["w"], r["sens.seed"]) for r in rows[3:]]


def test_the_distributions_have_their_moments_and_ranges():
    varies = parse_vary(["m=normal(5, 0.25)", "kd=uniform(0.1, 0.2)", "n=4,6,8"])
    draws = instances(None, 4000, varies, seed=11, seeded=[])
    m = np.array([float(d["m"]) for d in draws])
    kd = np.array([float(d["kd"]) for d in draws])
    assert m.mean() == pytest.approx(5.0, abs=0.02) and m.std() == pytest.approx(0.25, rel=0.05)
    assert kd.min() >= 0.1 and kd.max() < 0.2 and kd.mean() == pytest.approx(0.15, abs=0.003)
    picks = [d["n"] for d in draws]
    assert set(picks) == {"4", "6", "8"} and all(900 < picks.count(v) < 1800 for v in ("4", "6", "8"))
    assert float(draws[0]["m"]) == float(repr(float(draws[0]["m"]))), "values are written to read back exactly"


def test_derived_seeds_are_whole_numbers_below_2_to_53_and_differ_by_draw_and_block():
    seeds = {derived_seed(0, j, p) for j in range(100) for p in ("a", "b")}
    assert len(seeds) == 200 and all(0 <= s < 2 ** 53 for s in seeds)
    assert derived_seed(7, 3, "sens") == derived_seed(7, 3, "sens")


@pytest.mark.parametrize("extra, message, hint", [
    (["--vary", "w=normal(2, 0.1)"], "--vary needs --monte-carlo N", "--monte-carlo 100"),
    (["--monte-carlo", "2", "--vary", "w=gauss(2, 0.1)"], "unknown distribution 'gauss'", ""),
    (["--monte-carlo", "2", "--vary", "w=normall(2, 0.1)"], "unknown distribution 'normall'", "did you mean 'normal'?"),
    (["--monte-carlo", "2", "--vary", "w=normal(2, -1)"], "sigma must be >= 0", ""),
    (["--monte-carlo", "2", "--vary", "w=uniform(3, 1)"], "needs low < high", ""),
    (["--monte-carlo", "2", "--vary", "w=normal(2)"], "expected two numbers", ""),
    (["--monte-carlo", "2", "--vary", "w=1,2", "--vary", "w=3,4"], "--vary w is given twice", ""),
    (["--monte-carlo", "2", "--vary", "w=1,2", "--sweep", "w=3,4"], "'w' is both swept and varied", ""),
    (["--monte-carlo", "0"], "", ""),
])
def test_monte_carlo_mistakes_are_refused_at_the_command_line(noisy, tmp_path, capsys, extra, message, hint):
    code = main(["run", str(noisy), "--out", str(tmp_path / "x")] + extra)
    err = capsys.readouterr().err
    if extra == ["--monte-carlo", "0"]:
        assert code == 0, "0 draws is a single run"
        return
    assert code == 2 and "<command line>" in err and message in err and hint in err, err


def test_nothing_to_vary_is_refused(tmp_path, capsys):
    path = tmp_path / "quiet.yaml"
    path.write_text("blockrun: 1\nblocks:\n  c: {type: Constant, value: 1.0}\nrecord: {c: c}\n")
    assert main(["run", str(path), "--monte-carlo", "3", "--out", str(tmp_path / "o")]) == 2
    assert "--monte-carlo: nothing to vary" in capsys.readouterr().err


def test_traces_are_written_only_with_keep_traces_and_change_nothing_else(noisy, tmp_path, capsys):
    args = ["run", str(noisy), "--monte-carlo", "4", "--vary", "w=normal(2, 0.1)", "--quiet"]
    assert main(args + ["--out", str(tmp_path / "lean")]) == 0
    assert main(args + ["--out", str(tmp_path / "full"), "--keep-traces"]) == 0
    assert sorted(p.name for p in (tmp_path / "lean").iterdir()) == ["run.json", "summary.csv", "summary.parquet"]
    assert len(list((tmp_path / "full" / "instances").iterdir())) == 4
    assert len(list((tmp_path / "full" / "traces").iterdir())) == 4
    assert _summary(tmp_path / "lean") == _summary(tmp_path / "full"), "batch without traces = runs one by one"
    assert main(["plot", str(tmp_path / "lean")]) == 0
    assert "of the metrics (no traces were kept)" in capsys.readouterr().out
    assert (tmp_path / "lean" / "metrics.png").read_bytes()[:4] == b"\x89PNG"


def test_a_lean_run_keeps_only_the_last_row_in_memory(noisy):
    """Without traces a batch keeps no table: the summary's final values come from the last row."""
    from blockrun.engine import compile, load
    from blockrun.engine.backends.fused import FusedSimulation
    from blockrun.engine.output.recording import Recording
    plan = compile(load(str(noisy)), batch=3)
    lean, full = Recording(plan, keep=False), Recording(plan)
    FusedSimulation(plan).run(recording=lean)
    FusedSimulation(plan).run(recording=full)
    lean.flush()
    assert lean._chunks == [] and len(lean) == len(full)
    np.testing.assert_array_equal(lean.last_rows, full._data()[1][-1])
