"""The diagram's `metrics:` section (#14 item 3): reducers against numpy on the recorded samples,
bit-identical whatever the chunking or batch, located errors, summary.csv and run.json."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import DiagramError, compile, load_text
from blockrun.engine.app.cli import main
from blockrun.engine.format.metrics import MetricsAccumulator

WAVE = """
blockrun: 1
name: wave
params: {{a: 2.0}}
simulation: {{t_end: 1.0, dt: 1.0e-3}}
blocks:
  s: {{type: Sine, amplitude: a, frequency: 1.5, bias: 0.25}}
  r: {{type: Ramp, slope: 1.0, start: 0.0}}
record:
  s: s
  r: r
metrics:
{metrics}
"""


def _metrics(body: str, **batch) -> tuple[dict, np.ndarray]:
    """Run WAVE with `body` as its metrics; return the metrics' values and the recorded times."""
    d = load_text(WAVE.format(metrics=body))
    plan = compile(d, **batch)
    from blockrun.engine.backends.fused import FusedSimulation
    from blockrun.engine.output.recording import Recording
    rec = Recording(plan)
    rec.metrics = MetricsAccumulator(d.metrics, plan)
    FusedSimulation(plan).run(recording=rec)
    rec.flush()
    return rec.metrics.values(), rec


def test_reducers_equal_numpy_on_the_recorded_samples():
    values, rec = _metrics("  hi: max(s)\n  lo: min(s)\n  avg: mean(s)\n  rms: rms(s - 0.25)\n"
                           "  sd: std(s)\n  first: initial(s)\n  last: final(r)\n  area: integral(r)\n"
                           "  peak_to_peak: max(s) - min(s)\n  scaled: max(s / a)\n  late: max(s * (t > 0.5))\n")
    times, table = rec._data()
    s, r = table[:, 0, 0], table[:, 0, 1]
    assert values["hi"][0] == s.max() and values["lo"][0] == s.min()
    assert values["avg"][0] == pytest.approx(s.mean(), rel=1e-14)
    assert values["rms"][0] == pytest.approx(np.sqrt(np.mean((s - 0.25) ** 2)), rel=1e-14)
    assert values["sd"][0] == pytest.approx(s.std(), rel=1e-12)
    assert values["first"][0] == s[0] == 0.25 and values["last"][0] == r[-1]
    assert values["area"][0] == pytest.approx(0.5, rel=1e-12)  # the trapezoid rule is exact for a ramp
    assert values["peak_to_peak"][0] == s.max() - s.min()
    assert values["scaled"][0] == pytest.approx(s.max() / 2.0, rel=1e-15)
    assert values["late"][0] == s[times > 0.5].max()


def test_a_metric_is_bit_identical_however_the_rows_arrive():
    d = load_text(WAVE.format(metrics="  m: mean(s)\n  i: integral(s * r)\n  d: std(s)\n"))
    plan = compile(d, batch=3)
    rng = np.random.default_rng(1)
    times = np.linspace(0.0, 1.0, 5001)
    table = rng.normal(size=(len(times), 3, 2))
    whole = MetricsAccumulator(d.metrics, plan)
    whole.add(times, table)
    pieces = MetricsAccumulator(d.metrics, plan)
    cuts = [0, 1, 7, 1000, 1001, 3500, len(times)]
    for a, b in zip(cuts, cuts[1:]):
        pieces.add(times[a:b], table[a:b])
    single = MetricsAccumulator(d.metrics, compile(d))
    single.add(times, table[:, 1:2, :])
    for name in ("m", "i", "d"):
        assert np.array_equal(whole.values()[name], pieces.values()[name]), name
        assert whole.values()[name][1] == single.values()[name][0], f"{name}: batch instance 1 = a single run"


@pytest.mark.parametrize("body, message, hint", [
    ("  m: max(ss)", "metric 'm': 'ss' is not a 'record' column", "did you mean 's'?"),
    ("  m: s + 1", "metric 'm' uses 's' outside a reducer", "final(s)"),
    ("  m: max(mean(s))", "metric 'm': reducers cannot be nested", "evaluated at each sample"),
    ("  m: 3", "metric 'm' reads no signal", "max(z)"),
    ("  m: rms(s", "metric 'm': invalid expression", ""),
    ("  m: max(s, r, 1ms)", "'1ms' is a number with a unit", "write 0.001"),
])
def test_metric_mistakes_are_located_with_a_hint(body, message, hint):
    with pytest.raises(DiagramError) as err:
        load_text(WAVE.format(metrics=body), "wave.yaml")
    assert message in err.value.message and hint in err.value.hint
    assert (err.value.loc.file, err.value.loc.line) == ("wave.yaml", 13)


def test_a_vector_column_is_refused_when_compiled_with_the_metric_named():
    text = WAVE.replace("  r: r\nmetrics:", "  r: r\n  v: m\nmetrics:").replace(
        "  r: {{type: Ramp", "  m: {{type: Mux, n: 2, inputs: [s, r]}}\n  r: {{type: Ramp")
    d = load_text(text.format(metrics="  top: max(v)"))
    with pytest.raises(DiagramError, match="metric 'top': 'v' is a vector column"):
        MetricsAccumulator(d.metrics, compile(d))


def test_run_json_and_the_sweep_summary_carry_the_metrics(tmp_path: Path):
    path = tmp_path / "wave.yaml"
    path.write_text(WAVE.format(metrics="  peak: max(s)\n  area: integral(r)"))
    assert main(["run", str(path), "--out", str(tmp_path / "one"), "--quiet"]) == 0
    info = json.loads((tmp_path / "one" / "run.json").read_text())
    assert info["metrics"]["area"] == pytest.approx(0.5, rel=1e-12)
    assert info["metrics"]["peak"] == pytest.approx(2.25, abs=1e-5)
    assert main(["run", str(path), "--out", str(tmp_path / "sw"), "--sweep", "a=1,3", "--quiet"]) == 0
    rows = list(csv.DictReader((tmp_path / "sw" / "summary.csv").open(newline="")))
    assert list(rows[0])[:6] == ["instance", "a", "status", "peak", "area", "final s"]
    t = np.arange(1001) * 1e-3  # the recorded samples: the peak is the largest sampled value
    expected = [float(np.max(a * np.sin(2 * np.pi * 1.5 * t) + 0.25)) for a in (1.0, 3.0)]
    assert [float(r["peak"]) for r in rows] == pytest.approx(expected, rel=1e-12)
