"""The numba backend (fused scalar code compiled with numba) against FusedSimulation and the
reference interpreter: same traces, same embedding API, same located faults, and a clear
`BackendUnavailable` for what it cannot compile."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import numba  # noqa: E402,F401  (the `test` extra installs it: these tests always run)

from blockrun.engine import DiagramError, Simulation, SimulationFault, compile, load  # noqa: E402
from blockrun.engine.plan.codegen import generate  # noqa: E402
from blockrun.engine.backends.fused import FusedSimulation  # noqa: E402
from blockrun.engine.backends.numba_backend import BackendUnavailable, NumbaSimulation, compile_numba  # noqa: E402
from blockrun.engine.output.recording import Recording  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DIAGRAMS = ROOT / "diagrams"


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """A private numba cache for this module (the user's ~/.cache stays untouched)."""
    return tmp_path_factory.mktemp("numba-cache")


def _pair(plan, cache: Path) -> tuple[FusedSimulation, NumbaSimulation]:
    return FusedSimulation(plan), NumbaSimulation(plan, cache_dir=cache)


def _same(a, b) -> None:
    assert np.array_equal(a.time, b.time)
    assert a.table().shape == b.table().shape
    np.testing.assert_allclose(b.table(), a.table(), rtol=1e-12, atol=1e-12)


# -- traces ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name, t_end", [("mass_spring.yaml", None), ("sampled_pi.yaml", None),
                                         ("pid_first_order.yaml", None), ("quad_fl.yaml", 3.0),
                                         ("quad_fl_sensors.yaml", 0.5)])
def test_same_traces_as_the_fused_backend(name, t_end, cache):
    plan = compile(load(DIAGRAMS / name))
    fused, fast = _pair(plan, cache)
    ref, out = fused.run(t_end), fast.run(t_end)
    assert len(out) == (plan.n_steps if t_end is None else round(t_end / plan.dt)) + 1
    _same(ref, out)
    assert fast.k == fused.k and np.array_equal(fast.x, fused.x)


def test_chunk_boundaries_and_record_every_give_the_fused_rows(cache):
    plan = compile(load(DIAGRAMS / "sampled_pi.yaml"))
    fused, fast = _pair(plan, cache)
    fast.CHUNK = 37  # rows and sampled blocks straddle many chunk boundaries
    for sim in (fused, fast):
        sim.step(5)  # start off the record grid
    _same(fused.run(1.3, record_every=7), fast.run(1.3, record_every=7))
    _same(fused.run(record_every=7), fast.run(record_every=7))
    assert fast.t == pytest.approx(plan.t_end)


def test_bool_signals_and_a_bool_host_input_are_carried_in_the_float_arrays(diagram_text, cache):
    d = diagram_text("""
    blockrun: 1
    simulation: {t_end: 1.0, dt: 0.01}
    blocks:
      gate: {type: Inport, value: 1.0, dtype: bool}
      s:    {type: Sine, frequency: 1.3}
      zoh:  {type: ZeroOrderHold, sample_time: 0.05, inputs: [s]}
      c:    {type: Compare, op: ">", constant: 0.2, inputs: [zoh]}
      both: {type: Logic, op: and, inputs: [c, gate]}
      sw:   {type: Switch, inputs: [s, both, low]}
      low:  {type: Constant, value: -1.0}
      th:   {type: TrackHold, inputs: [s, c]}
      x:    {type: Integrator, inputs: [sw]}
      flag: {type: Outport, inputs: [both]}
    record: {x: x, sw: sw, th: th, both: both}
    """)
    plan = compile(d)
    fused, fast = _pair(plan, cache)
    for sim in (fused, fast):
        assert sim.output("flag") == np.bool_(False)   # sin(0) = 0 is not > 0.2
    _same(fused.run(0.5), fast.run(0.5))
    for sim in (fused, fast):
        sim.set_input("gate", False)
    _same(fused.run(), fast.run())
    assert fast.output("flag").dtype == np.bool_ and fast.signal("c") == fused.signal("c")


def test_expression_code_with_floor_compiles(diagram_text, cache):
    """The scalar code uses math.floor (garbage in numba beyond 2**63): the numba module
    rewrites it, and names reused values with plain assignments (numba cannot type ``:=``)."""
    d = diagram_text("""
    blockrun: 1
    simulation: {t_end: 0.5, dt: 0.01}
    blocks:
      u: {type: Sine, amplitude: 2.0, frequency: 3.0}
      f: {type: Expression, expression: "sign(u - 0.2) + max(u, 0.5 * u) + floor(u * 1e20) * 1e-20",
          inputs: {u: u}}
    record: {f: f}
    """)
    plan = compile(d)
    assert "math.floor" in generate(plan).source
    fused, fast = _pair(plan, cache)
    assert ":=" not in fast.code.source and "math.floor" not in fast.code.source
    _same(fused.run(), fast.run())


@pytest.mark.parametrize("solver", ["euler", "heun", "rk4"])
def test_a_derivative_in_a_pid_loop_gives_the_interpreters_numbers_bit_for_bit(diagram_text, cache, solver):
    """The Derivative's value is computed in the pass at t_k and held over the solver's stages
    in every backend; its Integrator dd reads e(t_n-1) - e(0) at t_n (the kick is conserved)."""
    d = diagram_text(f"""
    blockrun: 1
    simulation: {{t_end: 1.0, dt: 0.01, solver: {solver}}}
    blocks:
      r:  {{type: Step, time: 0.1, after: [1.0, -2.0]}}
      e:  {{type: Sum, signs: "+-", inputs: [r, y]}}
      ie: {{type: Integrator, initial: [0.0, 0.0], inputs: [e]}}
      de: {{type: Derivative, inputs: [e]}}
      dd: {{type: Integrator, initial: [0.0, 0.0], inputs: [de]}}
      u:  {{type: Sum, signs: "+++", inputs: [e, ie, kd]}}
      kd: {{type: Gain, gain: 0.5, inputs: [de]}}
      y:  {{type: Integrator, initial: [0.0, 0.0], inputs: [u]}}
    record: {{e: e, de: de, dd: dd, y: y}}
    """)
    plan = compile(d)
    fused, fast = _pair(plan, cache)
    want = Simulation(plan).run()
    for got in (fused.run(), fast.run()):
        np.testing.assert_array_equal(got.time, want.time)
        np.testing.assert_array_equal(got.table(), want.table())
    assert np.array_equal(fast.x, fused.x)
    np.testing.assert_allclose(want["dd"][1:], want["e"][:-1] - want["e"][0], rtol=0, atol=1e-12)


# -- the generated module and its cache ----------------------------------------------------------------


def test_generated_module_is_a_file_in_the_cache_with_a_compiled_loop(cache):
    code = compile_numba(compile(load(DIAGRAMS / "mass_spring.yaml")), cache)
    assert code.path == cache / f"br_{code.sha256}.py" and code.path.read_text() == code.source
    assert "def run_chunk(k0, k1, dt, X, XD, H, HOST, rows, every):" in code.source
    assert '@_njit("void(float64, int64' in code.source and "cache=True" not in code.source
    assert code.step.targetoptions["error_model"] == "numpy"
    assert code.step._cache.cache_path == str(cache / "__pycache__")   # numba's cache: beside the module
    assert "_b0." not in code.source and "(-4.0) * s0_0" in code.source   # literals, no dispatch
    X, XD, H, HOST = np.array([1.0, 0.0]), np.zeros(0), np.zeros(0), np.zeros(0)
    rows = np.full((3, code.width), np.nan)
    assert code.run_chunk(0, 10, 1e-3, X, XD, H, HOST, rows, 4) == 3   # rows of k = 0, 4, 8
    assert rows[0].tolist() == [1.0, 0.0] and np.isfinite(rows).all() and X[0] < 1.0


_CHILD = """
import json, sys
from blockrun.engine import compile, load
plan = compile(load(sys.argv[1]))
assert "numba" not in sys.modules
from blockrun.engine.backends.numba_backend import NumbaSimulation
assert "numba" not in sys.modules          # importing the backend does not import numba
sim = NumbaSimulation(plan)                # default cache: $XDG_CACHE_HOME/blockrun/numba
stats = [f.stats for f in (sim.code.step, sim.code.observe, sim.code.run_chunk)]
print(json.dumps({"path": str(sim.code.path), "x_end": float(sim.run().table()[-1, 1]),
                  "hits": sum(sum(s.cache_hits.values()) for s in stats),
                  "misses": sum(sum(s.cache_misses.values()) for s in stats)}))
"""


def test_a_second_process_loads_the_machine_code_from_the_disk_cache(tmp_path):
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "xdg"))
    env.pop("NUMBA_CACHE_DIR", None)
    argv = [sys.executable, "-c", _CHILD, str(DIAGRAMS / "mass_spring.yaml")]
    runs = [json.loads(subprocess.run(argv, env=env, cwd=tmp_path, capture_output=True, text=True,
                                      check=True).stdout) for _ in range(2)]
    first, second = runs
    folder = tmp_path / "xdg" / "blockrun" / "numba"
    assert Path(first["path"]).parent == folder
    for p in (tmp_path / "xdg", folder.parent, folder, folder / "__pycache__"):   # private (cachedir)
        assert p.stat().st_mode & 0o777 == 0o700
    assert first["misses"] == 3 and first["hits"] == 0       # compiled step, observe, run_chunk
    assert second["misses"] == 0 and second["hits"] == 3     # ... and loaded them from disk
    assert second["x_end"] == first["x_end"]


# -- embedding --------------------------------------------------------------------------------------------


def _drive(sim) -> list[tuple]:
    """A host loop: set the force every step, read the outputs."""
    seen = []
    for i in range(60):
        sim.set_input("force", np.sin(0.1 * i) * 3.0)
        sim.step()
        seen.append((sim.t, float(sim.output("position")), float(sim.output("velocity")),
                     float(sim.signal("net.out")), float(sim.signal("force"))))
    return seen


def test_embedding_api_is_the_same_on_cart(cache):
    plan = compile(load(DIAGRAMS / "cart.yaml"))
    fused, fast = _pair(plan, cache)
    assert fast.output("position") == 0.0 and fast.t == 0.0 and fast.k == 0
    np.testing.assert_allclose(np.array(_drive(fast)), np.array(_drive(fused)), rtol=1e-12, atol=1e-15)
    assert fast.k == fused.k == 60
    with pytest.raises(KeyError):
        fast.set_input("nope", 1.0)
    with pytest.raises(KeyError):
        fast.output("nope")
    with pytest.raises(ValueError):
        fast.set_input("force", [1.0, 2.0])
    # snapshot / restore repeat a run exactly, host input included
    fast.set_input("force", 2.0)
    snap = fast.snapshot()
    first = fast.run(5.0)
    fast.set_input("force", -7.0)
    fast.step(13)
    fast.restore(snap)
    assert fast.k == 60 and fast.signal("force") == 2.0
    again = fast.run(5.0)
    assert np.array_equal(first.table(), again.table())
    fused.set_input("force", 2.0)
    _same(fused.run(5.0), first)
    fast.reset()
    assert fast.k == 0 and fast.output("velocity") == 0.0 and fast.signal("force") == 0.0


# -- faults --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("block", [
    "{type: Sqrt, inputs: [r]}",                      # math.sqrt(-x): NaN in numba
    "{type: Product, ops: '*/', inputs: [one, r]}",   # 1 / 0.0 at t = 0.5: Inf (error_model numpy)
])
def test_fault_is_reported_like_the_interpreter(diagram_text, cache, block):
    d = diagram_text(f"""
    blockrun: 1
    simulation: {{t_end: 1.0, dt: 0.01}}
    blocks:
      r:   {{type: Ramp, slope: -1.0, initial: 0.5}}
      one: {{type: Constant, value: 1.0}}
      q:   {block}
      y:   {{type: Integrator, inputs: [q]}}
    record: {{y: y, q: q}}
    """)
    plan = compile(d)
    fast = NumbaSimulation(plan, cache_dir=cache)
    fast.CHUNK = 20  # the fault is in the third chunk: the rows before it must stay recorded
    faults, recs = [], []
    for sim in (Simulation(plan), fast):
        rec = Recording(plan)
        with pytest.raises(SimulationFault) as err:
            sim.run(recording=rec)
        faults.append((err.value.block, err.value.port, err.value.step, err.value.t))
        recs.append(rec)
    assert faults[0] == faults[1] and faults[0][:2] == ("q", "out") and 45 <= faults[0][2] <= 55
    np.testing.assert_array_equal(recs[1].table(), recs[0].table())
    assert len(recs[1]) == faults[0][2]   # every step before the faulty one


def test_a_nan_nobody_uses_does_not_stop_the_run(diagram_text, cache):
    d = diagram_text("""
    blockrun: 1
    simulation: {t_end: 0.1, dt: 0.01}
    blocks:
      r:   {type: Ramp, slope: -1.0, start: 0.05, initial: 0.0}
      q:   {type: Sqrt, inputs: [r]}
      sel: {type: Switch, inputs: [q, never, zero]}      # never selects the NaN
      never: {type: Compare, op: ">", constant: 1.0, inputs: [r]}
      zero: {type: Constant, value: 0.0}
      y:   {type: Integrator, inputs: [one]}
      one: {type: Constant, value: 1.0}
    record: {y: y, sel: sel}
    """)
    plan = compile(d)
    ref = Simulation(plan).run()
    fast = NumbaSimulation(plan, cache_dir=cache)
    np.testing.assert_array_equal(fast.run().table(), ref.table())
    assert np.isnan(fast.signal("q")) and fast.signal("sel") == 0.0


# -- what it cannot run ------------------------------------------------------------------------------------


def _unavailable(d) -> BackendUnavailable:
    with pytest.raises(BackendUnavailable) as err:
        NumbaSimulation(compile(d))
    assert isinstance(err.value, RuntimeError) and not isinstance(err.value, DiagramError)
    return err.value


def test_a_block_called_through_numpy_is_unavailable_and_named(diagram_text):
    err = _unavailable(diagram_text("""
    blockrun: 1
    simulation: {t_end: 0.1, dt: 0.01}
    blocks:
      path: {type: Trajectory, kind: waypoints, times: [0, 1], points: [[0, 0, 0], [0, 0, 1]]}
      loop: {type: Trajectory, kind: circle}
    record: {path: path.position, loop: loop.position}
    """))
    assert err.blocks == ("path",)
    assert "path (Trajectory (output))" in str(err) and "loop" not in str(err)
    assert "a table search" in str(err)


def test_noisy_sensors_run_and_match_the_interpreter_bit_for_bit(diagram_text, cache):
    """The counter-based noise (engine/model/noise.py) is traced: numba runs it, with the same
    numbers as the interpreter and the fused backend."""
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {t_end: 0.1, dt: 0.01}
    blocks:
      att: {type: Constant, value: [0.1, 0.2, 0.3]}
      sensed: {type: AttitudeSensor, noise_std: 0.01, seed: 3, inputs: [att]}
      imu: {type: IMU, sample_time: 0.02, seed: 5, inputs: [att, att]}
    record: {sensed: sensed, gyro: imu.gyro, accel: imu.accel}
    """))
    ref = Simulation(plan).run()
    fused, fast = _pair(plan, cache)
    assert np.array_equal(fast.run().table(), ref.table())
    assert np.array_equal(fused.run().table(), ref.table())
    assert np.all(ref["sensed"] != 0.0) and np.any(ref["sensed"][0] != ref["sensed"][1])


def test_a_host_joystick_runs_and_matches_the_fused_backend_bit_for_bit(diagram_text, cache):
    """A Joystick with source 'input' (what 'blockrun fly' flies) compiles: its clip and dead band
    are emitted on the host cells, with numpy's operations in numpy's order."""
    plan = compile(diagram_text("""
    blockrun: 1
    simulation: {t_end: 0.05, dt: 0.01}
    blocks:
      sticks: {type: Joystick, source: input, deadband: 0.1}
      g: {type: Gain, gain: 2.0, inputs: [sticks.left_y]}
      i: {type: Integrator, inputs: [sticks.right_x]}
    record: {lx: sticks.left_x, g: g, rx: sticks.right_x, ry: sticks.right_y, i: i}
    """))
    fused, fast = _pair(plan, cache)
    for value in ([0.05, 0.7, -0.0, -1.5], [-0.3, 2.0, 1.0, 0.1], [0.0, -1.0, -0.55, 0.1000001]):
        for sim in (fused, fast):
            sim.set_input("sticks", value)
        a, b = fused.run(fused.t + 0.02), fast.run(fast.t + 0.02)
        assert np.array_equal(a.table(), b.table())
    assert fast.signal("sticks.right_x") == (0.55 - 0.1) / 0.9 * -1


def test_without_numba_the_backend_is_unavailable(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)  # `import numba` raises ImportError
    with pytest.raises(BackendUnavailable, match=r"needs numba: pip install 'blockrun\[fast\]'"):
        NumbaSimulation(compile(load(DIAGRAMS / "mass_spring.yaml")))
