"""The FMU block's errors: each located (file, line, column of the value at fault) with a hint,
through `blockrun validate` and `blockrun run`, never a traceback."""
from __future__ import annotations

import csv
import re
import shutil
import sys
import zipfile
from pathlib import Path

import pytest

from blockrun.engine.app.cli import main

ROOT = Path(__file__).resolve().parents[2]
CART = (ROOT / "diagrams" / "cart.yaml").read_text()

BLOW_UP = """\
blockrun: 1
name: blow_up
simulation: {t_end: 10.0, dt: 0.01, solver: euler}
blocks:
  u: {type: Inport}
  x: {type: Integrator, initial: 1.0, inputs: [sum]}
  k: {type: Gain, gain: 1.0e4, inputs: [x]}
  sum: {type: Sum, signs: "++", inputs: [k, u]}
record:
  x: x
"""


def host(path: str, extra: str = "", dt: float = 0.01, t_end: float = 1.0) -> str:
    """A diagram whose line 7 is the FMU block's `path` and line 8 its `extra` line."""
    return f"""blockrun: 1
name: host
params: {{kk: 1.5}}
simulation: {{t_end: {t_end}, dt: {dt}}}
blocks:
  plant:
    type: FMU
    path: {path}
    {extra}
    inputs: [f]
  f: {{type: Constant, value: 1.0}}
record:
  y: plant.x
"""


def refused(tmp_path: Path, text: str, capfd, line: int) -> tuple[str, str]:
    """Validate `text`: exit 2, one located error at `line` and a hint; returns (message, hint)."""
    path = tmp_path / "host.yaml"
    path.write_text(text)
    code = main(["validate", str(path)])
    out, err = capfd.readouterr()
    assert code == 2 and "Traceback" not in out + err, err
    lines = err.rstrip("\n").split("\n")
    m = re.match(rf"^{re.escape(str(path))}:(\d+):\d+: error: (.*)$", lines[0])
    assert m and int(m.group(1)) == line, err
    assert len(lines) == 2 and lines[1].startswith("  hint: "), err
    return m.group(2), lines[1][len("  hint: "):]


@pytest.fixture(scope="module")
def cart(fmu_of) -> Path:
    return fmu_of(CART, "cart")


def test_a_missing_file(tmp_path, capfd):
    message, hint = refused(tmp_path, host("nothere.fmu"), capfd, 8)
    assert message == "plant: parameter 'path' of FMU: FMU file 'nothere.fmu' not found"
    assert "relative to the diagram's file" in hint and str(tmp_path / "nothere.fmu") in hint


def test_a_file_that_is_not_a_zip(tmp_path, capfd):
    (tmp_path / "notes.fmu").write_text("not an archive\n")
    message, hint = refused(tmp_path, host("notes.fmu"), capfd, 8)
    assert message.endswith("'notes.fmu' is not an FMU: it is not a zip archive") and "modelDescription" in hint


def test_a_zip_without_a_model_description(tmp_path, capfd):
    with zipfile.ZipFile(tmp_path / "other.fmu", "w") as z:
        z.writestr("readme.txt", "hello")
    message, _ = refused(tmp_path, host("other.fmu"), capfd, 8)
    assert message.endswith("'other.fmu' is not an FMU: the archive has no modelDescription.xml")


def _rewritten(cart: Path, target: Path, old: str, new: str) -> None:
    with zipfile.ZipFile(cart) as src, zipfile.ZipFile(target, "w") as dst:
        for item in src.namelist():
            data = src.read(item)
            if item == "modelDescription.xml":
                data = data.decode().replace(old, new).encode()
            dst.writestr(item, data)


def test_an_fmu_without_a_co_simulation_interface(cart, tmp_path, capfd):
    target = tmp_path / "me.fmu"
    with zipfile.ZipFile(cart) as z:
        xml = z.read("modelDescription.xml").decode()
    cosim = re.search(r"<CoSimulation [^>]*>", xml).group(0)
    _rewritten(cart, target, cosim, '<ModelExchange modelIdentifier="cart">')
    _rewritten_end = target.with_name("me2.fmu")
    _rewritten(target, _rewritten_end, "</CoSimulation>", "</ModelExchange>")
    message, hint = refused(tmp_path, host("me2.fmu"), capfd, 8)
    assert message.endswith("'me2.fmu': it has no co-simulation interface (a model-exchange FMU)")
    assert "export it for co-simulation" in hint


def test_an_unknown_parameter_name(cart, tmp_path, capfd):
    message, hint = refused(tmp_path, host(str(cart), "params: {cc: 1.0}"), capfd, 9)
    assert message == "plant: parameter 'params' of FMU: the FMU has no settable parameter 'cc'"
    assert hint == "did you mean 'c'?"


@pytest.mark.parametrize("value, words", [("[1.0, 2.0]", "parameter 'c' of the FMU takes a number"),
                                          ("2 * kx", "unknown name 'kx'"),
                                          ("true", "expected a number, an expression or a list of them")])
def test_a_params_value_of_the_wrong_kind(cart, tmp_path, capfd, value, words):
    message, _ = refused(tmp_path, host(str(cart), f"params: {{c: {value}}}"), capfd, 9)
    assert message.startswith("plant: parameter 'params' of FMU: ") and words in message


def test_a_params_value_the_fmu_refuses_quotes_its_log(cart, tmp_path, capfd):
    message, hint = refused(tmp_path, host(str(cart), "params: {m: 0.0}"), capfd, 9)
    assert message.startswith("plant: FMU: the FMU refused to start: fmi2SetReal (setting the params) failed: "
                              "parameter 'm' = 0 refused: a value the diagram computes from it cannot be "
                              "evaluated: divide by zero (as 'blockrun run --set m=0' refuses it)")
    assert "params" in hint


def test_a_sample_time_not_a_multiple_of_dt(cart, tmp_path, capfd):
    message, hint = refused(tmp_path, host(str(cart), "sample_time: 0.015"), capfd, 9)
    assert message == "plant: sample time 0.015 s is not a whole multiple of the step dt = 0.01 s"
    assert "multiple of dt" in hint


def test_without_fmpy_the_error_gives_the_pip_command(cart, tmp_path, capfd, monkeypatch):
    copy = tmp_path / "copy.fmu"  # a file the block has not read yet
    shutil.copyfile(cart, copy)
    monkeypatch.setitem(sys.modules, "fmpy", None)
    message, hint = refused(tmp_path, host("copy.fmu"), capfd, 8)
    assert message.endswith("'copy.fmu': FMPy is not installed")
    assert "pip install 'blockrun[fmi]'" in hint


def test_a_failing_step_stops_the_run_with_the_fmus_message_and_keeps_the_rows(fmu_of, tmp_path, capfd):
    fmu = fmu_of(BLOW_UP, "blow_up")
    text = host(str(fmu), t_end=2.0).replace("y: plant.x", "y: plant.x\n  f: f")
    (tmp_path / "host.yaml").write_text(text)
    code = main(["run", str(tmp_path / "host.yaml"), "--out", str(tmp_path / "out")])
    out, err = capfd.readouterr()
    assert code == 1 and "Traceback" not in err, err
    m = re.search(r"runtime error: plant: FMU '(.+?)': fmi2DoStep from t = ([\d.]+) s failed: (.+) "
                  r"\(t = ([\d.]+) s, step (\d+)\)", err)
    assert m, err
    assert m.group(1) == fmu.name and m.group(2) == m.group(4) and "NaN or Inf" in m.group(3), err
    rows = list(csv.reader(open(tmp_path / "out" / "signals.csv")))
    assert rows[0] == ["time", "y", "f"]
    step = int(m.group(5))
    assert len(rows) - 1 == step and float(rows[-1][0]) == (step - 1) * 0.01  # every row before the step
    assert f"kept the {step} samples recorded" in err


def test_an_fmu_that_cannot_set_its_state_starts_again_on_reset_and_refuses_other_rewinds(cart, tmp_path):
    from blockrun.engine import Simulation, SimulationFault, compile, load
    target = tmp_path / "plain.fmu"
    _rewritten(cart, target, 'canGetAndSetFMUstate="true"', 'canGetAndSetFMUstate="false"')
    (tmp_path / "host.yaml").write_text(host("plain.fmu"))
    sim = Simulation(compile(load(tmp_path / "host.yaml")))
    sim.step(20)
    first = sim.signal("plant.x")
    snap = sim.snapshot()
    sim.step(5)
    sim.reset()  # back to t = 0: the FMU is instantiated again
    sim.step(20)
    assert sim.signal("plant.x") == first
    sim.restore(snap)
    with pytest.raises(SimulationFault) as caught:
        sim.step(1)
    assert caught.value.block == "plant" and caught.value.t == pytest.approx(0.2)
    assert "cannot go back to the FMU's state at t = 0.2 s: it cannot get and set its state" in caught.value.message
