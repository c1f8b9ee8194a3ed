"""What a sweep or Monte Carlo run leaves (#14 item 3): summary.parquet beside summary.csv (same
columns in the same order, typed), the --keep-traces Parquet dataset partitioned by instance
(traces/instance=K/part-0.parquet), no stale parts from an earlier run, and `blockrun plot`
drawing the instances from the dataset (item 5)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest

from blockrun.engine import compile, load
from blockrun.engine.app import runner
from blockrun.engine.app.cli import main
from blockrun.engine.backends import start
from blockrun.engine.output import parquet

from .test_montecarlo import NOISY as MONTE_CARLO_NOISY, _summary

# test_montecarlo's noisy oscillator, shorter and coarser, recording a vector too, with a figure
NOISY = (MONTE_CARLO_NOISY.replace("{t_end: 0.5, dt: 1.0e-3}", "{t_end: 0.2, dt: 1.0e-2}")
         .replace("  xm: xs.out1\n", "  xm: xs.out1\n  p: p3\n")
         + "plots:\n  motion:\n    panels:\n      - {signals: [x, xm], unit: m}\n")


@pytest.fixture
def noisy(tmp_path: Path) -> Path:
    path = tmp_path / "noisy.yaml"
    path.write_text(NOISY)
    return path


def _monte_carlo(noisy: Path, n: int, *extra: str) -> list[str]:
    return ["run", str(noisy), "--sweep", "k=1,2", "--monte-carlo", str(n), "--vary", "w=normal(2, 0.1)",
            "--seed", "3", "--quiet", *extra]


def test_summary_parquet_has_the_csv_columns_in_order_with_their_types(noisy, tmp_path):
    out = tmp_path / "mc"
    assert main(_monte_carlo(noisy, 2, "--out", str(out))) == 0
    rows = _summary(out)
    table = pq.read_table(out / "summary.parquet")
    assert table.column_names == list(rows[0])
    assert table.column_names[:5] == ["instance", "k", "w", "sens.seed", "status"]  # command-line order
    types = dict(zip(table.column_names, table.schema.types))
    assert types["instance"] == pa.int64() and types["sens.seed"] == pa.int64()
    assert types["k"] == types["w"] == types["lowest"] == types["final x"] == pa.float64()
    assert types["status"] == pa.string()
    for name in table.column_names:           # the same values: floats exactly, as the CSV's repr
        kind = {pa.int64(): int, pa.float64(): float, pa.string(): str}[types[name]]
        assert table.column(name).to_pylist() == [kind(r[name]) for r in rows], name
    info = json.loads((out / "run.json").read_text())
    assert info["outputs"] == {"summary.csv": True, "summary.parquet": True, "instances": None, "traces": None}


def test_a_sweep_run_one_by_one_writes_summary_parquet_too(noisy, tmp_path):
    out = tmp_path / "sw"
    assert main(["run", str(noisy), "--sweep", "k=1,2", "--sweep", "w=2.0,sqrt(4.5)", "--out", str(out),
                 "-q"]) == 0
    table = pq.read_table(out / "summary.parquet")
    assert table.column_names == list(_summary(out)[0])
    assert table.schema.field("k").type == pa.float64()
    assert table.schema.field("w").type == pa.string()    # an expression among the values: the text as given
    assert table.column("w").to_pylist() == ["2.0", "sqrt(4.5)", "2.0", "sqrt(4.5)"]
    assert json.loads((out / "run.json").read_text())["outputs"]["summary.parquet"] is True


def test_without_pyarrow_only_summary_csv_is_written_and_run_json_says_why(noisy, tmp_path, monkeypatch):
    def missing():
        raise parquet.ParquetUnavailable("Parquet output needs pyarrow: pip install 'blockrun[parquet]'")
    monkeypatch.setattr(parquet, "require_pyarrow", missing)
    monkeypatch.setattr(runner, "ONE_BY_ONE_MAX", 2)       # 4 instances: a batch
    out = tmp_path / "mc"
    assert main(_monte_carlo(noisy, 2, "--out", str(out), "--keep-traces")) == 0
    assert sorted(p.name for p in out.iterdir()) == ["instances", "run.json", "summary.csv"]
    outputs = json.loads((out / "run.json").read_text())["outputs"]
    assert outputs["summary.parquet"] is False and outputs["traces"] is None
    assert outputs["instances"] == "instances/NNN/signals.csv", "the traces are kept all the same"
    assert "summary.parquet and traces/ not written" in outputs["missing"]
    assert "pip install 'blockrun[parquet]'" in outputs["missing"]


def _dataset(folder: Path) -> pa.Table:
    return pads.dataset(folder / "traces", partitioning="hive").to_table()


def _instance(table: pa.Table, i: int, column: str) -> np.ndarray:
    mask = np.asarray(table.column("instance").to_numpy()) == i
    return table.column(column).to_numpy()[mask]


def test_keep_traces_writes_a_dataset_readable_in_one_call(noisy, tmp_path):
    out = tmp_path / "mc"                                 # 4 instances run one by one: folders and dataset
    assert main(_monte_carlo(noisy, 2, "--out", str(out), "--keep-traces")) == 0
    assert sorted(p.name for p in (out / "traces").iterdir()) == [f"instance={i}" for i in range(4)]
    table = _dataset(out)
    assert table.num_rows == 4 * 21 and "p[2]" in table.column_names
    for i in range(4):
        rows = np.loadtxt(out / "instances" / f"{i:03d}" / "signals.csv", delimiter=",", skiprows=1)
        np.testing.assert_array_equal(_instance(table, i, "xm"), rows[:, 2])   # bit for bit
        np.testing.assert_array_equal(_instance(table, i, "time"), rows[:, 0])
    part = pq.read_table(out / "traces" / "instance=2" / "part-0.parquet")
    assert part.schema.field("time").metadata[b"unit"] == b"s"
    meta = json.loads(part.schema.metadata[b"blockrun"])
    assert meta["instance"] == 2 and meta["overrides"]["k"] == "2"
    frame = pytest.importorskip("pandas").read_parquet(out / "traces")
    assert len(frame) == 4 * 21 and sorted(frame["instance"].astype(int).unique()) == [0, 1, 2, 3]
    outputs = json.loads((out / "run.json").read_text())["outputs"]
    assert outputs["instances"] == "instances/NNN/signals.csv" and outputs["traces"].startswith("traces/")


def test_a_large_batch_keeps_its_traces_in_the_dataset_only(noisy, tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "ONE_BY_ONE_MAX", 2)       # 4 instances: a batch
    out = tmp_path / "mc"
    assert main(_monte_carlo(noisy, 2, "--out", str(out), "--keep-traces")) == 0
    assert sorted(p.name for p in out.iterdir()) == ["run.json", "summary.csv", "summary.parquet", "traces"]
    info = json.loads((out / "run.json").read_text())
    reference = start(compile(load(str(noisy)), batch=info["instances"])).run()
    table = _dataset(out)
    for i in range(4):
        np.testing.assert_array_equal(_instance(table, i, "xm"), reference["xm"][:, i])
        np.testing.assert_array_equal(_instance(table, i, "p[1]"), reference["p"][:, i, 1])
    assert info["outputs"]["instances"] is None


def test_a_second_run_leaves_no_stale_parts_and_foreign_files_are_refused(noisy, tmp_path, capsys):
    out = tmp_path / "mc"
    assert main(_monte_carlo(noisy, 3, "--out", str(out), "--keep-traces")) == 0
    assert len(list((out / "traces").iterdir())) == 6
    assert main(_monte_carlo(noisy, 1, "--out", str(out), "--keep-traces")) == 0   # replaces it: 2 instances
    assert sorted(p.name for p in (out / "traces").iterdir()) == ["instance=0", "instance=1"]
    assert _dataset(out).num_rows == 2 * 21
    (out / "traces" / "instance=1" / "notes.txt").write_text("mine")
    assert main(_monte_carlo(noisy, 1, "--out", str(out), "--keep-traces")) == 2
    assert "traces/instance=1/notes.txt, which blockrun did not write" in capsys.readouterr().err


def test_plot_draws_every_instance_from_the_dataset(noisy, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(runner, "ONE_BY_ONE_MAX", 2)
    out = tmp_path / "mc"
    assert main(_monte_carlo(noisy, 2, "--out", str(out), "--keep-traces")) == 0
    assert main(["plot", str(out)]) == 0
    assert "wrote 2 figures of 4 instances" in capsys.readouterr().out
    assert sorted(p.name for p in out.glob("*.png")) == ["metrics.png", "motion.png"]
    assert main(["plot", str(out), "--each"]) == 2
    assert "give --out DIR" in capsys.readouterr().err
    figs = tmp_path / "each"
    assert main(["plot", str(out), "--each", "--out", str(figs), "-q"]) == 0
    assert sorted(p.name for p in figs.iterdir()) == ["000", "001", "002", "003"]
    assert (figs / "003" / "motion.png").read_bytes()[:4] == b"\x89PNG"
    assert main(_monte_carlo(noisy, 2, "--out", str(out), "--keep-traces")) == 0, "figures are blockrun's own"


def test_colour_by_a_swept_value_from_the_dataset(noisy, tmp_path, monkeypatch):
    from matplotlib.colors import to_rgba
    from blockrun.engine.format.diagram import load as load_diagram
    from blockrun.engine.output import ensemble
    monkeypatch.setattr(runner, "ONE_BY_ONE_MAX", 2)
    out = tmp_path / "mc"
    assert main(_monte_carlo(noisy, 2, "--out", str(out), "--keep-traces")) == 0
    info = json.loads((out / "run.json").read_text())
    members = ensemble.read_trace_members(out, info["batch"], info["units"])
    assert [i for i, _ in members] == [0, 1, 2, 3]
    drawn = []

    def figure(spec, runs, title, colours):
        drawn.append(colours)
        fig = ensemble._new_figure(4, 3)
        fig.add_subplot()
        return fig
    monkeypatch.setattr(ensemble, "ensemble_time_figure", figure)
    ensemble.plot_ensemble(out, members, load_diagram(str(noisy)).plots, tmp_path / "f", "png", "noisy", "k")
    low, high = to_rgba(drawn[0][0]), to_rgba(drawn[0][3])
    assert drawn[0][0] == drawn[0][1] and drawn[0][2] == drawn[0][3] and low != high   # k = 1, 1, 2, 2


@pytest.mark.parametrize("fmt", ["npz", "parquet"])
def test_the_dataset_of_a_sweep_run_one_by_one_holds_what_each_instance_wrote(noisy, tmp_path, fmt):
    from blockrun.engine.output.plotting import read_signals
    out = tmp_path / fmt
    assert main(["run", str(noisy), "--sweep", "k=1,2,3", "--keep-traces", "--format", fmt, "--out", str(out),
                 "-q"]) == 0
    table = _dataset(out)
    for i in range(3):
        signals = read_signals(out / "instances" / f"{i:03d}" / f"signals.{fmt}")
        np.testing.assert_array_equal(_instance(table, i, "time"), signals.time)
        np.testing.assert_array_equal(_instance(table, i, "p[2]"), signals.columns["p"][:, 2])
