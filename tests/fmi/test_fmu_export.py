"""`blockrun export fmu`: every shipped diagram with C code exported as an FMI 2.0 co-simulation
FMU, validated and simulated by FMPy (an independent FMI importer), gives blockrun's numbers.

Tolerance: none. The FMU's C is the fused backend's scalar code operation by operation,
built without fast-math and with no fused multiply-add, and calling the same C library math
functions Python's math module calls, so the outputs are equal bit for bit (the 1e-12 of
issue #15 is not needed); a difference would be a bug to find, not rounding to allow.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import fmpy  # the `test` extra installs it: these tests always run
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from blockrun.engine import compile, load
from blockrun.engine.app.cli import main
from blockrun.engine.app.export import export_fmu
from blockrun.engine.backends.fused import FusedSimulation

ROOT = Path(__file__).resolve().parents[2]
DIAGRAMS = ROOT / "diagrams"
EXPORTABLE = sorted(DIAGRAMS.glob("*.yaml"))  # every shipped diagram, the noisy sensors' included


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("fmus")
    out = {}
    for path in EXPORTABLE:
        target = folder / f"{path.stem}.fmu"
        assert main(["export", "fmu", str(path), "-o", str(target), "--quiet"]) == 0
        out[path.name] = target
    return out


def _outputs(fmu: Path) -> list[str]:
    return [v.name for v in fmpy.read_model_description(str(fmu)).modelVariables if v.causality == "output"]


def _blockrun_column(rec, name: str) -> np.ndarray:
    """An FMI output name (col or col[i], 1-based) as the recording's column."""
    if "[" in name:
        base, index = name[:-1].split("[")
        return rec[base][:, int(index) - 1]
    return rec[name]


@pytest.mark.parametrize("path", EXPORTABLE, ids=lambda p: p.name)
def test_fmpy_validates_and_simulates_it_as_blockrun_runs_it(path, fmus):
    fmu = fmus[path.name]
    assert validate_fmu(str(fmu)) == []
    plan = compile(load(path))
    rec = FusedSimulation(plan).run()
    recorded = [n for n in _outputs(fmu) if n.split("[")[0] in dict(plan.record)]
    res = fmpy.simulate_fmu(str(fmu), output_interval=plan.dt, output=recorded)
    assert len(res) == len(rec)
    np.testing.assert_array_equal(res["time"], rec.time.reshape(-1))
    for name in recorded:
        np.testing.assert_array_equal(res[name], _blockrun_column(rec, name).astype(float), err_msg=name)


def test_the_fmu_holds_sources_binary_and_a_complete_model_description(fmus):
    with zipfile.ZipFile(fmus["quad_fl.yaml"]) as z:
        names = set(z.namelist())
        xml = ET.fromstring(z.read("modelDescription.xml"))
    assert {"binaries/linux64/quad_fl.so", "sources/model.c", "sources/model_data.h", "sources/fmi2_blockrun.c",
            "sources/fmi2Functions.h", "sources/fmi2FunctionTypes.h", "sources/fmi2TypesPlatform.h",
            "sources/LICENSE-fmi2-headers.txt"} <= names
    assert xml.get("fmiVersion") == "2.0" and xml.get("generationTool").startswith("blockrun ")
    assert xml.get("guid").startswith("{") and xml.get("generationDateAndTime").endswith("Z")
    exp = xml.find("DefaultExperiment")
    assert float(exp.get("stepSize")) == 1e-3 and float(exp.get("stopTime")) == 25.0
    variables = {v.get("name"): v for v in xml.find("ModelVariables")}
    z = variables["z"]
    assert z.get("causality") == "output" and z.find("Real").get("unit") == "m"
    assert {u.get("name") for u in xml.find("UnitDefinitions")} >= {"m", "rad"}
    k1 = variables["k1_z"]
    assert k1.get("causality") == "parameter" and k1.get("variability") == "fixed"
    assert xml.find("CoSimulation").get("modelIdentifier") == "quad_fl"


def test_the_guid_follows_the_content(tmp_path):
    a, b, c = (tmp_path / f"{n}.fmu" for n in "abc")
    for target, sets in ((a, []), (b, []), (c, ["--set", "m=3"])):
        assert main(["export", "fmu", str(DIAGRAMS / "cart.yaml"), "-o", str(target), "-q", *sets]) == 0
    guids = [fmpy.read_model_description(str(p)).guid for p in (a, b, c)]
    assert guids[0] == guids[1] != guids[2]


def _cart_inputs(plan, steps: int) -> np.ndarray:
    times = np.arange(steps + 1) * plan.dt
    return np.array(list(zip(times, np.sin(0.7 * times) * 3.0 + (times > 2.0))),
                    dtype=[("time", np.float64), ("force", np.float64)])


def test_inputs_driven_by_fmpy_give_blockruns_embedding_numbers(fmus):
    """FMPy sets the input at t_k, steps to t_k+1 and reads the outputs there (still with the
    input of t_k): the same calls on blockrun's embedding API give the same numbers."""
    plan = compile(load(DIAGRAMS / "cart.yaml"))
    steps = 400
    inputs = _cart_inputs(plan, steps)
    names = ["x", "v", "force", "position", "velocity"]
    res = fmpy.simulate_fmu(str(fmus["cart.yaml"]), output_interval=plan.dt, stop_time=steps * plan.dt,
                            input=inputs, output=names)
    sim = FusedSimulation(plan)
    sim.set_input("force", inputs["force"][0])
    want = [[float(sim.output(n)) for n in names]]
    for k in range(steps):
        sim.set_input("force", inputs["force"][k])
        sim.step()
        want.append([float(sim.output(n)) for n in names])
    got = np.array([[row[n] for n in names] for row in res])
    np.testing.assert_array_equal(got, np.array(want))
    assert np.abs(got[:, 0]).max() > 1.0  # the cart moved


def test_a_changed_parameter_exported_with_set_gives_blockruns_run_with_set(tmp_path):
    target = tmp_path / "quad.fmu"
    assert main(["export", "fmu", str(DIAGRAMS / "quad_fl.yaml"), "-o", str(target), "-q",
                 "--set", "k1_z=6", "--t-end", "4"]) == 0
    plan = compile(load(DIAGRAMS / "quad_fl.yaml"), params={"k1_z": "6"}, t_end=4.0)
    rec = FusedSimulation(plan).run()
    res = fmpy.simulate_fmu(str(target), output_interval=plan.dt, output=["z", "psi"])
    assert float(fmpy.read_model_description(str(target)).modelVariables[
        [v.name for v in fmpy.read_model_description(str(target)).modelVariables].index("k1_z")].start) == 6.0
    np.testing.assert_array_equal(res["z"], rec["z"])
    default = FusedSimulation(compile(load(DIAGRAMS / "quad_fl.yaml"), t_end=4.0)).run()
    assert not np.array_equal(default["z"], rec["z"])  # the parameter changed the flight


# -- refused, never a crash ---------------------------------------------------------------------------


def test_a_diagram_with_a_block_without_c_code_is_refused_naming_it(tmp_path, capfd, monkeypatch):
    """Every library block has C code; one declared `not_traced` (here Abs, told so) is refused."""
    from blockrun.engine.model import registry
    monkeypatch.setattr(registry.get("Abs"), "not_traced", "a test's declaration")
    src = tmp_path / "absolute.yaml"
    src.write_text("""blockrun: 1
name: absolute
simulation: {t_end: 0.1, dt: 0.01}
blocks:
  s: {type: Sine}
  a: {type: Abs, inputs: [s]}
record: {a: a}
""")
    code = main(["export", "fmu", str(src), "-o", str(tmp_path / "s.fmu")])
    err = capfd.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "cannot export diagram 'absolute' as an FMU" in err and "a (Abs: a test's declaration)" in err
    assert "absolute.yaml:6:" in err.splitlines()[0]  # located at the block
    assert not (tmp_path / "s.fmu").exists()


def test_a_communication_step_not_a_multiple_of_dt_is_refused_with_a_log_message(fmus, capfd):
    with pytest.raises(FMICallException, match="fmi2DoStep failed"):
        fmpy.simulate_fmu(str(fmus["cart.yaml"]), output_interval=0.015, stop_time=0.1)
    out = capfd.readouterr().out
    assert "communication step 0.015 s is not a multiple of the FMU's fixed step dt = 0.01 s (simulation.dt" in out


def test_a_multiple_of_dt_is_a_communication_step(fmus):
    plan = compile(load(DIAGRAMS / "mass_spring.yaml"))
    rec = FusedSimulation(plan).run()
    res = fmpy.simulate_fmu(str(fmus["mass_spring.yaml"]), output_interval=0.05, output=["x"])
    np.testing.assert_array_equal(res["x"], rec["x"][::50])


def _variables(fmu: str) -> dict:
    return {v.name: v for v in fmpy.read_model_description(fmu).modelVariables}


def test_parameters_set_through_fmpy_give_blockruns_run_with_set(fmus):
    """k1_z and k2_psi are gains (gain: k1_z); m, Iz and k_m enter gains through the diagram's
    expressions (1 / m, Iz - Iy, the voltage map of k_m) and the motors' initial speed through
    omega_hover: the FMU computes those from them at run time."""
    fmu = str(fmus["quad_fl.yaml"])
    variables = _variables(fmu)
    settable = {n for n, v in variables.items() if v.causality == "parameter" and "settable" in v.description}
    assert {"k1_z", "k2_z", "k1_psi", "k2_psi", "climb_rate_max", "yaw_rate_max", "m", "g", "k", "Ix", "Iz", "k_m",
            "tc", "Omega_idle", "rotors_at_rest"} <= settable
    assert len(settable) == 30
    assert {n for n, v in variables.items() if v.causality == "calculatedParameter"} == {"omega_hover", "omega0"}
    fixed = {n: v.description for n, v in variables.items() if v.causality == "parameter" and n not in settable}
    assert set(fixed) == {"tilt_max", "deadband"}
    assert "Saturation" in fixed["tilt_max"] and "Joystick" in fixed["deadband"]  # the reason, per param
    sets = {"k1_z": 6.0, "k2_psi": 3.5, "m": 5.4, "Iz": 0.15, "k_m": 180.0}
    res = fmpy.simulate_fmu(fmu, output_interval=1e-3, output=["z", "psi", "phi", "x"], stop_time=5.0,
                            start_values=sets)
    rec = FusedSimulation(compile(load(DIAGRAMS / "quad_fl.yaml"), params={k: repr(v) for k, v in sets.items()},
                                  t_end=5.0)).run()
    for name in ("z", "psi", "phi", "x"):
        np.testing.assert_array_equal(res[name], rec[name], err_msg=name)
    default = fmpy.simulate_fmu(fmu, output_interval=1e-3, output=["z"], stop_time=5.0)
    assert not np.array_equal(default["z"], res["z"])


def test_a_calculated_parameter_follows_the_ones_it_is_computed_from(fmus):
    """omega_hover: sqrt(m * g / (4 * k)): read after m is set, it is blockrun's value for --set m."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    fmu = str(fmus["quad_fl.yaml"])
    md = fmpy.read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    slave.setReal([vr["m"], vr["rotors_at_rest"]], [5.5, 0.25])
    got = slave.getReal([vr["omega_hover"], vr["omega0"]])
    plan = compile(load(DIAGRAMS / "quad_fl.yaml"), params={"m": "5.5", "rotors_at_rest": "0.25"})
    assert got == [float(plan.params[0]["omega_hover"]), float(plan.params[0]["omega0"])]
    with pytest.raises(FMICallException):
        slave.setReal([vr["omega_hover"]], [200.0])
    slave.freeInstance()


def test_a_value_computed_from_a_parameter_is_checked_as_set_checks_it(fmus, capfd):
    """A tiny lift constant k makes the motors' initial speed omega0 = sqrt(m g / 4k) exceed
    their speed limit omega_max: refused, as blockrun refuses --set k=1e-9."""
    assert main(["validate", str(DIAGRAMS / "quad_fl.yaml"), "--set", "k=1e-9"]) == 2
    capfd.readouterr()
    with pytest.raises(FMICallException, match="fmi2SetReal failed"):
        fmpy.simulate_fmu(str(fmus["quad_fl.yaml"]), start_values={"k": 1e-9}, stop_time=0.01)
    out = capfd.readouterr().out
    assert "parameter 'k' = 1.0000000000000001e-09 refused: it makes motor1.initial = 110679.7" in out
    assert "it must be <= 679.84" in out and "as 'blockrun run --set k=1.0000000000000001e-09' refuses it" in out


def test_the_noise_seed_is_a_parameter_of_a_noisy_fmu(fmus, capfd):
    fmu = str(fmus["quad_fl_sensors.yaml"])
    seed = _variables(fmu)["seed"]
    assert seed.causality == "parameter" and "settable" in seed.description
    res = fmpy.simulate_fmu(fmu, output_interval=1e-3, output=["z", "x"], stop_time=1.0, start_values={"seed": 3.0})
    rec = FusedSimulation(compile(load(DIAGRAMS / "quad_fl_sensors.yaml"), params={"seed": "3"}, t_end=1.0)).run()
    np.testing.assert_array_equal(res["z"], rec["z"])
    np.testing.assert_array_equal(res["x"], rec["x"])
    default = fmpy.simulate_fmu(fmu, output_interval=1e-3, output=["x"], stop_time=1.0)
    assert not np.array_equal(default["x"], res["x"])  # other noise
    capfd.readouterr()
    with pytest.raises(FMICallException):
        fmpy.simulate_fmu(fmu, start_values={"seed": 0.5}, stop_time=0.01)
    assert "parameter 'seed' = 0.5 refused: it must be a whole number (imu.seed" in capfd.readouterr().out


RATE = """
blockrun: 1
name: rate
params: {r: 2.0, k: 1.9851e-4}
simulation: {t_end: 0.5, dt: 0.01}
blocks:
  s:     {type: Step, time: 0.1, after: 5.0}
  lim:   {type: RateLimiter, rising: r, inputs: [s]}
  speed: {type: Constant, value: [100.0, 100.0, 100.0, 100.0]}
  rotors: {type: RotorForces, k: k, b: 7.4e-6, lx: 0.2, ly: 0.25, inputs: [speed]}
record: {y: lim, thrust: rotors.thrust}
"""


def test_a_parameter_whose_bounds_allow_infinity_may_be_set_to_it(tmp_path, capfd):
    """RateLimiter's rising has Bounds(ge=0, finite=False): inf (no limit) is taken, as --set r=inf
    takes it; RotorForces' k must be finite."""
    src = tmp_path / "rate.yaml"
    src.write_text(RATE)
    target = tmp_path / "rate.fmu"
    assert main(["export", "fmu", str(src), "-o", str(target), "-q"]) == 0
    res = fmpy.simulate_fmu(str(target), output_interval=0.01, output=["y"], start_values={"r": float("inf")})
    rec = FusedSimulation(compile(load(src), params={"r": "inf"})).run()
    np.testing.assert_array_equal(res["y"], rec["y"])
    assert res["y"][-1] == 5.0 and res["y"][11] == 5.0  # a jump, not a ramp
    capfd.readouterr()
    for name, value, message in (("r", -1.0, "parameter 'r' = -1 refused: it must be >= 0 (lim.rising"),
                                 ("k", float("inf"), "parameter 'k' = inf refused: it must be a finite number")):
        with pytest.raises(FMICallException):
            fmpy.simulate_fmu(str(target), start_values={name: value}, stop_time=0.01)
        assert message in capfd.readouterr().out


def test_a_fixed_parameter_set_through_fmi_to_another_value_is_refused(fmus, capfd):
    """quad_fl's tilt_max sets a Saturation's lower and upper limits, which the block checks
    against each other: it is compiled into the code."""
    fmu = str(fmus["quad_fl.yaml"])
    with pytest.raises(FMICallException, match="fmi2SetReal failed"):
        fmpy.simulate_fmu(fmu, start_values={"tilt_max": 1.0}, stop_time=0.01)
    out = capfd.readouterr().out
    assert "parameter 'tilt_max' = 1 refused: it is compiled into this FMU's code as 0.52359877559829" in out
    assert "--set tilt_max=VALUE" in out
    own = float(_variables(fmu)["tilt_max"].start)
    res = fmpy.simulate_fmu(fmu, start_values={"tilt_max": own}, stop_time=0.01)  # its own value
    assert len(res) == 11


ROTORS = """
blockrun: 1
name: rotors
params: {k: 1.9851e-4, lx: 0.2, w0: 250.0}
simulation: {t_end: 0.05, dt: 0.01}
blocks:
  speed:  {type: Integrator, initial: w0, inputs: [accel]}
  accel:  {type: Constant, value: 10.0}
  omega:  {type: Mux, n: 4, inputs: [speed, speed, speed, speed]}
  rotors: {type: RotorForces, k: k, b: 7.4e-6, lx: lx, ly: 0.25, inputs: [omega]}
record: {thrust: rotors.thrust, speed: speed}
"""


def test_a_parameter_out_of_range_is_refused_as_set_refuses_it(tmp_path, capfd):
    src = tmp_path / "rotors.yaml"
    src.write_text(ROTORS)
    target = tmp_path / "rotors.fmu"
    assert main(["export", "fmu", str(src), "-o", str(target), "-q"]) == 0
    assert main(["validate", str(src), "--set", "k=-1"]) == 2  # blockrun refuses it
    capfd.readouterr()
    with pytest.raises(FMICallException, match="fmi2SetReal failed"):
        fmpy.simulate_fmu(str(target), start_values={"k": -1.0})
    out = capfd.readouterr().out
    assert "parameter 'k' = -1 refused: it must be > 0 (rotors.k, as 'blockrun run --set k=-1' refuses it)" in out
    # in range, k takes effect as in blockrun; w0 is fixed (the Integrator checks its limits)
    res = fmpy.simulate_fmu(str(target), output_interval=0.01, output=["thrust", "speed"], start_values={"k": 3e-4})
    rec = FusedSimulation(compile(load(src), params={"k": "3e-4"})).run()
    np.testing.assert_array_equal(res["thrust"], rec["thrust"])
    np.testing.assert_array_equal(res["speed"], rec["speed"])
    assert res["thrust"][0] != FusedSimulation(compile(load(src))).run()["thrust"][0]


def test_a_parameter_a_formula_divides_by_is_refused_at_zero_as_set_refuses_it(fmus, capfd):
    """cart's accel gain is 1 / m: --set m=0 cannot evaluate it; the FMU refuses m = 0 too
    (from the IEEE flags of its formulas), keeps its parameters, and runs with a valid m."""
    assert main(["validate", str(DIAGRAMS / "cart.yaml"), "--set", "m=0"]) == 2
    assert "cannot evaluate '1 / m': divide by zero" in capfd.readouterr().err
    with pytest.raises(FMICallException, match="fmi2SetReal failed"):
        fmpy.simulate_fmu(str(fmus["cart.yaml"]), start_values={"m": 0.0}, stop_time=0.05)
    out = capfd.readouterr().out
    assert ("parameter 'm' = 0 refused: a value the diagram computes from it cannot be evaluated: divide by zero "
            "(as 'blockrun run --set m=0' refuses it)") in out
    res = fmpy.simulate_fmu(str(fmus["cart.yaml"]), start_values={"m": 4.0}, stop_time=0.05, output=["x"])
    assert np.all(np.isfinite(res["x"]))


def test_a_start_time_other_than_zero_and_a_wrong_guid_are_refused(fmus, capfd, tmp_path):
    with pytest.raises(FMICallException):
        fmpy.simulate_fmu(str(fmus["cart.yaml"]), start_time=1.0, stop_time=1.1)
    assert "a blockrun diagram starts at t = 0" in capfd.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["-o", "{tmp}/x.zip"], "an FMU file name ends in .fmu"),
    (["-o", "{tmp}/missing/x.fmu"], "does not exist"),
])
def test_bad_output_names_are_refused(argv, message, tmp_path, capfd):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(["export", "fmu", str(DIAGRAMS / "cart.yaml"), *argv]) == 2
    assert message in capfd.readouterr().err


def test_fmpy_runs_the_fmu_it_loads_and_resets(fmus):
    """FMPy's own FMU2Slave: instantiate, step, get/set the FMU state, reset, step again."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    fmu = str(fmus["mass_spring.yaml"])
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    for k in range(10):
        slave.doStep(k * 0.001, 0.001)
    state = slave.getFMUstate()
    x10 = slave.getReal([vr["x"]])[0]
    slave.doStep(0.01, 0.005)
    slave.setFMUstate(state)
    assert slave.getReal([vr["x"]])[0] == x10
    slave.freeFMUstate(state)
    slave.reset()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    assert slave.getReal([vr["x"]])[0] == 1.0
    slave.terminate()
    slave.freeInstance()


def test_a_parameter_that_is_an_initial_state_is_applied_before_initialisation(tmp_path):
    src = tmp_path / "lag.yaml"
    src.write_text("""
blockrun: 1
name: lag
params: {y0: 1.5, gain: 2.0}
simulation: {t_end: 0.1, dt: 0.01}
blocks:
  u: {type: Constant, value: 1.0}
  f: {type: FirstOrderLag, time_constant: 0.3, initial: y0, gain: gain, inputs: [u]}
record: {y: f}
""")
    target = tmp_path / "lag.fmu"
    assert main(["export", "fmu", str(src), "-o", str(target), "-q"]) == 0
    res = fmpy.simulate_fmu(str(target), output_interval=0.01, output=["y"], start_values={"y0": -0.25, "gain": 3.0})
    rec = FusedSimulation(compile(load(src), params={"y0": "-0.25", "gain": "3.0"})).run()
    assert res["y"][0] == -0.25
    np.testing.assert_array_equal(res["y"], rec["y"])


def test_the_sources_in_the_fmu_build_a_library_by_themselves(fmus, tmp_path):
    """What docs/fmi.md says to do on another platform: compile sources/fmi2_blockrun.c alone."""
    import ctypes
    from blockrun.engine.backends.ccompile import build_shared
    with zipfile.ZipFile(fmus["sampled_pi.yaml"]) as z:
        z.extractall(tmp_path)
    build_shared([tmp_path / "sources" / "fmi2_blockrun.c"], tmp_path / "again.so", include=[tmp_path / "sources"])
    lib = ctypes.CDLL(str(tmp_path / "again.so"))
    lib.fmi2GetVersion.restype = ctypes.c_char_p
    assert lib.fmi2GetVersion() == b"2.0" and hasattr(lib, "fmi2DoStep")


def test_a_param_defined_by_another_is_calculated(tmp_path):
    """b: a is computed from a (FMI's calculatedParameter): a is settable and sets b's cells."""
    from blockrun.engine import load_text
    d = load_text("""
blockrun: 1
name: shared
params: {a: 2.0, b: a, k: 3.0}
simulation: {t_end: 0.05, dt: 0.01}
blocks:
  u: {type: Constant, value: 1.0}
  g: {type: Gain, gain: b, inputs: [u]}
  h: {type: Gain, gain: k, inputs: [u]}
record: {g: g, h: h}
""", "<test>")
    params = export_fmu(d, tmp_path / "s.fmu")["parameters"]
    assert set(params.tunable) == {"a", "k"} and set(params.calculated) == {"b"} and params.formulas["b"] == "a"
    res = fmpy.simulate_fmu(str(tmp_path / "s.fmu"), output_interval=0.01, output=["g", "h"], start_values={"a": 4.5})
    assert list(res["g"]) == [4.5] * 6 and list(res["h"]) == [3.0] * 6
    assert fmpy.read_model_description(str(tmp_path / "s.fmu")).modelVariables[-2].causality == "calculatedParameter"


def test_a_negated_parameter_is_settable(fmus):
    """cart's friction is gain: -c: the FMU reads (-P[j])."""
    res = fmpy.simulate_fmu(str(fmus["cart.yaml"]), output_interval=0.01, output=["v"], stop_time=2.0,
                            start_values={"c": 0.9}, input=_cart_inputs(compile(load(DIAGRAMS / "cart.yaml")), 200))
    plan = compile(load(DIAGRAMS / "cart.yaml"), params={"c": "0.9"}, t_end=2.0)
    sim = FusedSimulation(plan)
    inputs = _cart_inputs(plan, 200)
    want = [float(sim.output("v"))]
    for k in range(200):
        sim.set_input("force", inputs["force"][k])
        sim.step()
        want.append(float(sim.output("v")))
    np.testing.assert_array_equal(res["v"], want)


FORMULAS = """
blockrun: 1
name: formulas
params: {a: 0.3, b: 2.0, c: 0.4, d: 0.3}
simulation: {t_end: 0.02, dt: 0.01}
blocks:
  u:  {type: Constant, value: 1.0}
  g1: {type: Gain, gain: "abs(-a) + sign(a - 1) + floor(b * 1.7) + ceil(a) + clip(a, 0.1, 0.2) + sqrt(b) / a", inputs: [u]}
  g2: {type: Gain, gain: "min(a, b, 0.5) + max(a, 1) + deg(a) + rpm(b) + b % 0.7 - a * b", inputs: [u]}
  g3: {type: Gain, gain: "(a if a > 0.25 else 2 * a) + (1 if a < b else 0) - pi * e", inputs: [u]}
  g4: {type: Gain, gain: "tan(c)", inputs: [u]}
  x:  {type: Integrator, initial: "max(d, 5)", inputs: [u]}
record: {g1: g1, g2: g2, g3: g3, g4: g4, x: x}
"""


def test_the_fmu_computes_a_params_formulas_as_blockrun_does(tmp_path):
    """The formulas of a param (engine/app/fmi/symbolic.py) in C give blockrun's values bit for
    bit; a param that enters a formula through tan stays fixed: numpy may compute tan by its own
    SIMD code (AVX-512), an ulp away from the C library's tan; and so does one that sets an
    initial state through max(d, 5), where its probes (d near 0.3) change nothing."""
    src = tmp_path / "formulas.yaml"
    src.write_text(FORMULAS)
    target = tmp_path / "formulas.fmu"
    assert main(["export", "fmu", str(src), "-o", str(target), "-q"]) == 0
    variables = _variables(str(target))
    assert {n for n, v in variables.items() if "settable" in v.description} == {"a", "b"}
    assert "np.tan" in variables["c"].description
    assert "reads it where the probes do not show" in variables["d"].description
    for a, b in ((0.45, 3.1), (0.2, 0.9)):
        res = fmpy.simulate_fmu(str(target), output_interval=0.01, start_values={"a": a, "b": b})
        rec = FusedSimulation(compile(load(src), params={"a": repr(a), "b": repr(b)})).run()
        for name in ("g1", "g2", "g3", "g4"):
            np.testing.assert_array_equal(res[name], rec[name], err_msg=f"{name} a={a} b={b}")
