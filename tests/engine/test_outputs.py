"""What a run writes besides its samples: units (from ports, through routing blocks, or stated
in `record`), seeds, Parquet files with their units and metadata, and sweeps run one by one
with a status per instance."""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pyarrow as pa  # the test extra installs it: a missing pyarrow is a failure, not a skip
import pyarrow.parquet as pq
import pytest

from blockrun.engine import compile
from blockrun.engine.app.cli import main
from blockrun.engine.format.diagram import load_text
from blockrun.engine.output.progress import ProgressBar
from blockrun.engine.base.units import header_units

ROOT = Path(__file__).resolve().parents[2]
QUAD = str(ROOT / "diagrams" / "quad_fl.yaml")
MASS = str(ROOT / "diagrams" / "mass_spring.yaml")


UNITS_DIAGRAM = """
blockrun: 1
blocks:
  quad: {type: QuadcopterDynamics, inputs: [w]}
  w: {type: Constant, value: [1, -1, 1, -1]}
  pos: {type: Demux, n: 3, inputs: [quad.position]}
  both: {type: Mux, n: 2, inputs: [pos.out1, pos.out2]}
  mixed: {type: Mux, n: 2, inputs: [pos.out1, quad.angles]}
  held: {type: ZeroOrderHold, sample_time: 0.01, inputs: [pos.out3]}
  k: {type: Gain, gain: 2, inputs: [pos.out1]}
  clock: {type: Clock}
record:
  x: pos.out1
  xy: both
  mixed: mixed
  z_held: held
  two_x: k
  two_x_stated: {signal: k, unit: m}
  t: clock
  rates: quad.rates
"""


def test_units_come_from_ports_through_routing_blocks_or_from_record() -> None:
    units = compile(load_text(UNITS_DIAGRAM, "units.yaml")).record_units
    # Demux/Mux/ZeroOrderHold pass m on; a Mux of m and rad, or a Gain, has no unit unless stated
    assert units == {"x": "m", "xy": "m", "mixed": "", "z_held": "m", "two_x": "", "two_x_stated": "m",
                     "t": "s", "rates": "rad/s"}
    header = ["time", "x", "xy[0]", "xy[1]", "rates[2]"]
    assert header_units(header, units) == {"time": "s", "x": "m", "xy[0]": "m", "xy[1]": "m", "rates[2]": "rad/s"}


def test_quad_fl_run_json_has_units_seeds_and_metadata(tmp_path: Path) -> None:
    out = tmp_path / "q"
    assert main(["run", QUAD, "--t-end", "0.05", "--out", str(out), "--quiet",
                 "--set", "rate_sensor.seed=42"]) == 0
    info = json.loads((out / "run.json").read_text())
    units = info["units"]
    assert units["time"] == "s" and units["z"] == "m" and units["vx"] == "m/s"
    assert units["phi"] == "rad" and units["omega1"] == "rad/s" and units["u1"] == "-"
    assert units["z_d"] == "m" and units["theta_d"] == "rad"
    assert set(units) == set(info["columns"])
    assert info["seeds"] == {"position_sensor": 0, "attitude_sensor": 0, "rate_sensor": 42}
    assert len(info["sha256"]) == 64 and info["params"]["k1_z"] == 2.0
    assert info["versions"]["numpy"] == np.__version__


def test_parquet_has_the_csv_values_units_and_run_metadata(tmp_path: Path) -> None:
    args = [QUAD, "--t-end", "0.2", "--quiet"]
    assert main(["run", *args, "--out", str(tmp_path / "c")]) == 0
    assert main(["run", *args, "--out", str(tmp_path / "p"), "--format", "parquet"]) == 0
    rows = list(csv.reader(io.StringIO((tmp_path / "c" / "signals.csv").read_text())))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    path = tmp_path / "p" / "signals.parquet"
    table = pq.read_table(path)
    assert table.column_names == header
    assert np.array_equal(np.column_stack([table.column(c).to_numpy() for c in header]), values)
    info = json.loads((tmp_path / "p" / "run.json").read_text())
    schema = table.schema
    assert {f.name: f.metadata[b"unit"].decode() for f in schema} == info["units"]
    described = json.loads(schema.metadata[b"blockrun"])
    for key in ("sha256", "params", "overrides", "seeds", "versions", "units", "dt", "solver"):
        assert described[key] == info[key], key
    assert described["versions"]["pyarrow"] == pa.__version__
    result = json.loads(pq.read_metadata(path).metadata[b"blockrun.result"])
    assert result["status"] == "ok" and result["rows"] == len(values) == info["rows"]
    assert result["t_final"] == pytest.approx(0.2)


def test_parquet_of_a_failed_run_keeps_its_samples_and_says_so(tmp_path: Path) -> None:
    d = tmp_path / "sqrt.yaml"
    d.write_text("blockrun: 1\nsimulation: {t_end: 2.0, dt: 0.01}\nblocks:\n  t: {type: Clock}\n"
                 "  minus: {type: Gain, gain: -1.0, inputs: [t]}\n  x: {type: Bias, bias: 1.0, inputs: [minus]}\n"
                 "  r: {type: Sqrt, inputs: [x]}\nrecord: {r: r, t: t}\n")   # sqrt(1 - t): NaN after t = 1
    assert main(["run", str(d), "--out", str(tmp_path / "o"), "--format", "parquet", "--quiet"]) == 1
    from blockrun.engine.output.parquet import read_parquet
    run = read_parquet(tmp_path / "o" / "signals.parquet")
    assert run.header == ["time", "r", "t"] and run.units["t"] == "s" and run.units["r"] == ""
    assert run.info["status"] == "failed" and "r.out: output of Sqrt block is NaN" in run.info["message"]
    assert len(run.data) == run.info["rows"] > 0 and run.data[-1, 0] == pytest.approx(1.0)
    assert run.info["t_final"] == run.column("time")[-1]
    np.testing.assert_array_equal(run.column("t"), run.data[:, 2])
    with pytest.raises(KeyError, match="the columns are time, r, t"):
        run.column("x")
    header, data, units, info = run  # still unpacks as the four parts
    assert header is run.header and info is run.info


def test_plot_reads_a_parquet_run(tmp_path: Path) -> None:
    out = tmp_path / "m"
    assert main(["run", MASS, "--t-end", "1", "--out", str(out), "--format", "parquet", "--quiet"]) == 0
    assert main(["plot", str(out), "--quiet"]) == 0
    assert list(out.glob("*.png"))


def test_small_sweep_runs_one_by_one_with_a_status_per_instance(tmp_path: Path) -> None:
    d = tmp_path / "sqrt.yaml"
    d.write_text("blockrun: 1\nparams: {b: 0.0}\nsimulation: {t_end: 1.0, dt: 0.01}\nblocks:\n"
                 "  t: {type: Clock}\n  x: {type: Bias, bias: b, inputs: [t]}\n  r: {type: Sqrt, inputs: [x]}\n"
                 "record: {r: r}\n")
    out = tmp_path / "sw"
    assert main(["run", str(d), "--sweep", "b=1,-0.5,2", "--out", str(out), "--quiet"]) == 1
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert float(rows[2]["final r"]) == pytest.approx(np.sqrt(3.0), rel=1e-12)
    info = json.loads((out / "run.json").read_text())
    assert info["mode"] == "one by one" and info["status"] == "failed" and info["statuses"][1] == "failed"
    failed = json.loads((out / "instances" / "001" / "run.json").read_text())
    assert failed["status"] == "failed" and failed["sweep"] == {"b": "-0.5"}
    assert (out / "instances" / "002" / "signals.csv").exists()


def test_one_by_one_equals_the_batch(tmp_path: Path) -> None:
    values = [str(1 + i / 10) for i in range(40)]          # 40 > ONE_BY_ONE_MAX (20): a batch
    assert main(["run", MASS, "--sweep", "w=" + ",".join(values), "--t-end", "1", "--out", str(tmp_path / "b"),
                 "--quiet"]) == 0
    assert main(["run", MASS, "--sweep", "w=" + ",".join(values[:3]), "--t-end", "1", "--out",
                 str(tmp_path / "s"), "--quiet"]) == 0
    assert json.loads((tmp_path / "b" / "run.json").read_text())["mode"] == "batch"
    for i in range(3):
        a = np.loadtxt(tmp_path / "b" / "instances" / f"{i:03d}" / "signals.csv", delimiter=",", skiprows=1)
        b = np.loadtxt(tmp_path / "s" / "instances" / f"{i:03d}" / "signals.csv", delimiter=",", skiprows=1)
        assert np.allclose(a, b, rtol=1e-12, atol=1e-14)


def test_sweep_instances_in_parquet_and_npz(tmp_path: Path) -> None:
    for fmt in ("parquet", "npz"):
        out = tmp_path / fmt
        assert main(["run", MASS, "--sweep", "w=1,2", "--t-end", "0.5", "--format", fmt, "--out", str(out),
                     "--quiet"]) == 0
        from blockrun.engine.output.plotting import read_signals
        s = read_signals(out / "instances" / "001" / f"signals.{fmt}")
        assert len(s.time) == 501 and s.columns["x"].shape == (501,)


def test_progress_line_names_the_instance() -> None:
    stream = io.StringIO()
    clock = iter([0.0, 5.0, 5.0, 5.0])
    bar = ProgressBar(stream, 0.001, delay=0.0, interval=0.0, clock=lambda: next(clock), label="instance 2/4 ")
    bar(500, 1000)
    assert stream.getvalue().startswith("\rinstance 2/4 [############------------]  50%  t = 0.5 / 1 s")


def test_parquet_without_pyarrow_is_a_usage_error_before_the_run(tmp_path: Path, monkeypatch, capsys) -> None:
    from blockrun.engine.output import parquet
    from blockrun.engine.app.cli import main

    def missing() -> None:
        raise parquet.ParquetUnavailable("Parquet output needs pyarrow: pip install 'blockrun[parquet]'")
    monkeypatch.setattr(parquet, "require_pyarrow", missing)
    assert main(["run", MASS, "--format", "parquet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--format parquet: Parquet output needs pyarrow" in err and "or use --format csv" in err
    assert not (tmp_path / "o").exists()


def test_a_kept_recording_holds_eight_bytes_a_value(tmp_path):
    """#17 item 25: rows recorded one at a time (the interpreter's npz path) are kept as float tables,
    so memory matches the 8 bytes per value that the output-size estimate assumes (it was ~16
    per value plus ~150 per row as a list of small arrays)."""
    import tracemalloc

    from blockrun.engine import compile, load
    from blockrun.engine.output.recording import Recording
    plan = compile(load(str(ROOT / "diagrams" / "mass_spring.yaml")))
    rec = Recording(plan)
    row = [np.zeros((1,) + (s or ())) for s in rec.shapes]
    rows = 5000
    tracemalloc.start()
    try:
        for i in range(rows):
            rec.append(i * 1e-3, [r + i for r in row])
        held, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert held / rows <= 8 * (rec.width + 1) * 1.25
    times, table = rec._data()
    assert len(times) == rows and table[-1, 0, 0] == rows - 1
