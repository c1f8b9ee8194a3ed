"""The one run driver (engine/backends/driver.py) and the backend protocol: every backend is run by the
same code, so chunking, recording, stop, progress, fault location and ``on_fault`` behave the
same on the interpreter, fused scalar and batch code, numba, and a minimal backend written here."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import Simulation, SimulationFault, compile
from blockrun.engine.backends import driver
from blockrun.engine.app.cli import main
from blockrun.engine.plan.codegen import generate
from blockrun.engine.backends.fused import FusedSimulation
from blockrun.engine.plan.layout import State
from blockrun.engine.backends.numba_backend import NumbaSimulation
from blockrun.engine.output.recording import Recording

COUNTER = """
blockrun: 1
simulation: {t_end: 0.05, dt: 0.001, solver: euler}
blocks:
  one: {type: Constant, value: 1.0}
  x:   {type: Integrator, initial: 0.0, inputs: [one]}
record: {x: x}
"""

# sqrt of a ramp that goes negative at t = 0.5 (step 51): NaN from there on (math.sqrt raises in
# fused scalar code; numba gives NaN; numpy gives NaN with a warning)
SQRT = """
blockrun: 1
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  r: {type: Ramp, slope: -1.0, start: 0.5, initial: 0.0}
  q: {type: Sqrt, inputs: [r]}
record: {q: q, r: r}
"""

# the NaN reaches a state: the integrator's derivative is NaN inside the solver's stages
STAGE = """
blockrun: 1
simulation: {t_end: 1.0, dt: 0.01}
blocks:
  r:   {type: Ramp, slope: -1.0, initial: 0.5}
  one: {type: Constant, value: 1.0}
  q:   {type: Product, ops: '*/', inputs: [one, r]}
  y:   {type: Integrator, inputs: [q]}
record: {y: y}
"""


class Counter:
    """A minimal backend for the driver: x_{k+1} = x_k + dt (Euler on x' = 1), in pure Python,
    holding its state as one float. It counts the driver's calls."""

    backend = "counter"
    CHUNK = 7

    def __init__(self, plan, poison_at: int = -1) -> None:
        self.plan, self.k, self.xv = plan, 0, 0.0
        self.poison_at = poison_at    # the state turns NaN on reaching this step
        self.advances: list[tuple[int, int, int]] = []

    def advance(self, stop: int, every: int, rows: list) -> None:
        self.advances.append((self.k, stop, every))
        while self.k < stop:
            if every > 0 and self.k % every == 0:
                rows.append(self.xv)
            self.xv += self.plan.dt * 1.0
            self.k += 1
            if self.k == self.poison_at:
                self.xv = float("nan")

    def table(self, rows: list) -> np.ndarray:
        return np.asarray(rows, dtype=float).reshape(len(rows), 1, 1)

    def record_row(self) -> np.ndarray:
        return np.array([[self.xv]])

    def state_finite(self) -> bool:
        return bool(np.isfinite(self.xv))

    def get_state(self) -> State:
        return State(self.k, np.array([[self.xv]]), (None,) * len(self.plan.xd0), {}, {})

    def set_state(self, state: State) -> None:
        self.k, self.xv = state.k, float(state.x[0, 0])

    def snapshot(self) -> tuple:
        return self.k, self.xv

    def restore(self, snap: tuple) -> None:
        self.k, self.xv = snap

    def reference(self) -> Simulation:
        return Simulation(self.plan)


def test_a_minimal_backend_is_chunked_recorded_and_matches_the_interpreter(diagram_text):
    plan = compile(diagram_text(COUNTER))
    sim = Counter(plan)
    ticks: list[tuple[int, int]] = []
    rec = driver.run(sim, record_every=3, progress=lambda k, end: ticks.append((k, end)))
    assert [a[:2] for a in sim.advances] == [(0, 7), (7, 14), (14, 21), (21, 28), (28, 35), (35, 42),
                                             (42, 49), (49, 50)]
    assert ticks == [(7, 50), (14, 50), (21, 50), (28, 50), (35, 50), (42, 50), (49, 50), (50, 50)]
    assert list(np.round(rec.time / plan.dt).astype(int)) == list(range(0, 50, 3)) + [50]
    reference = Simulation(plan).run(record_every=3)
    np.testing.assert_array_equal(rec.time, reference.time)
    np.testing.assert_array_equal(rec.table(), reference.table())


def test_stop_ends_the_run_after_a_chunk_and_records_that_step(diagram_text):
    plan = compile(diagram_text(COUNTER))
    sim = Counter(plan)
    polls: list[int] = []

    def stop() -> bool:
        polls.append(sim.k)
        return sim.k >= 14
    rec = driver.run(sim, stop=stop)
    assert polls == [7, 14] and sim.k == 14
    assert list(np.round(rec.time / plan.dt).astype(int)) == list(range(15))   # rows 0 .. 14


def test_an_interrupt_keeps_the_rows_of_the_steps_taken(diagram_text):
    plan = compile(diagram_text(COUNTER))
    sim = Counter(plan)
    real = sim.advance

    def interrupted(stop: int, every: int, rows: list) -> None:
        if sim.k >= 7:  # the second chunk is interrupted after three steps
            real(sim.k + 3, every, rows)
            raise KeyboardInterrupt
        real(stop, every, rows)
    sim.advance = interrupted
    rec = Recording(plan)
    with pytest.raises(KeyboardInterrupt):
        driver.run(sim, recording=rec)
    assert sim.k == 10 and len(rec) == 10 and rec.last_time == pytest.approx(9 * plan.dt)


def test_a_fault_of_a_minimal_backend_is_located_by_the_reference(diagram_text):
    """The counter's state turns NaN at step 20, inside a chunk of 25: the driver replays the
    chunk, does step 20 on the interpreter (which names the integrator) and raises at step 20
    with the rows of steps 0 .. 19 recorded."""
    plan = compile(diagram_text(COUNTER))
    sim = Counter(plan, poison_at=20)
    sim.CHUNK = 25
    rec = Recording(plan)
    with pytest.raises(SimulationFault) as err:
        driver.run(sim, recording=rec)
    assert (err.value.block, err.value.port, err.value.step) == ("x", "out", 20)
    assert sim.k == 20 and len(rec) == 20
    assert [a[:2] for a in sim.advances] == [(0, 25)] + [(k, k + 1) for k in range(20)]


# -- the real backends ---------------------------------------------------------------------------------


def _backends(plan, cache: Path) -> dict:
    return {"interpreted": Simulation(plan), "fused": FusedSimulation(plan),
            "fused batch": FusedSimulation(plan, generate(plan, batch=True)),
            "numba": NumbaSimulation(plan, cache_dir=cache)}


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("numba-cache")


@pytest.mark.parametrize("text", [SQRT, STAGE], ids=["domain", "stage"])
def test_the_fault_names_the_same_block_port_and_step_on_every_backend(diagram_text, cache, text):
    plan = compile(diagram_text(text))
    seen, tables = {}, {}
    for name, sim in _backends(plan, cache).items():
        sim.CHUNK = 16  # the fault is in a later chunk: the rows before it stay recorded
        rec = Recording(plan)
        with pytest.raises(SimulationFault) as err:
            sim.run(recording=rec)
        seen[name] = (err.value.format(), sim.k)
        tables[name] = rec.table()
    assert len(set(seen.values())) == 1, seen
    message, k = seen["interpreted"]
    assert k == round(err.value.t / plan.dt) and len(tables["interpreted"]) == k
    for name, table in tables.items():
        np.testing.assert_array_equal(table, tables["interpreted"], err_msg=name)


@pytest.mark.parametrize("record_every", [1, 3])
def test_on_fault_warn_keeps_going_on_every_backend(diagram_text, cache, record_every):
    plan = compile(diagram_text(SQRT))
    results = {}
    for name, sim in _backends(plan, cache).items():
        sim.CHUNK = 16
        rec = sim.run(on_fault="warn", record_every=record_every)
        results[name] = (sim.faults, sim.first_fault.format(), sim.k, rec.time, rec.table())
    faults, first, k, time, table = results["interpreted"]
    assert k == 100 and "q.out" in first and "t = 0.51" in first
    # the recorded steps from 51 on and the last one (q reaches no state: other steps are clean)
    assert faults == len(set(range(51, 101, record_every)) | {100})
    for name, (f, msg, kk, tt, tab) in results.items():
        assert (f, msg, kk) == (faults, first, k), name
        np.testing.assert_array_equal(tt, time, err_msg=name)
        np.testing.assert_array_equal(tab, table, err_msg=name)   # NaN where the interpreter has it
    assert np.isnan(table[-1, 1]) and table[-1, 2] == -0.5   # time, q, r


def test_a_run_from_an_unrecorded_step_records_its_start_on_every_backend(diagram_text, cache):
    plan = compile(diagram_text(SQRT), t_end=0.3)
    tables = {}
    for name, sim in _backends(plan, cache).items():
        sim.step(4)
        rec = sim.run(record_every=10)
        tables[name] = (rec.time, rec.table())
    time, table = tables["interpreted"]
    assert list(np.round(time / plan.dt).astype(int)) == [4, 10, 20, 30]
    for name, (t, tab) in tables.items():
        np.testing.assert_array_equal(t, time, err_msg=name)
        np.testing.assert_array_equal(tab, table, err_msg=name)


def test_step_checks_the_state_and_check_finite_every_signal_on_every_backend(diagram_text, cache):
    """docs/embedding.md: step() raises when the state is NaN/Inf; a NaN that reaches no state
    (q = sqrt of a negative, from step 51) is found by check_finite(), named alike everywhere."""
    plan = compile(diagram_text(SQRT))
    messages = set()
    for name, sim in _backends(plan, cache).items():
        sim.step(40)
        sim.check_finite()            # all finite at step 40
        sim.step(20)                  # q is NaN, the state (none) is not: no fault from step()
        with pytest.raises(SimulationFault) as err:
            sim.check_finite()
        assert (err.value.block, err.value.port, err.value.step) == ("q", "out", 60), name
        messages.add(err.value.format())
    assert len(messages) == 1


def test_on_fault_must_be_stop_or_warn(diagram_text):
    plan = compile(diagram_text(COUNTER))
    with pytest.raises(ValueError, match="on_fault must be 'stop' or 'warn'"):
        FusedSimulation(plan).run(on_fault="ignore")


@pytest.mark.parametrize("backend", ["fused", "numba"])
def test_cli_on_fault_warn_runs_on_the_backend_asked_for(tmp_path, capsys, backend):
    """--on-fault warn used to switch to the interpreter silently; now every backend takes it."""
    d = tmp_path / "blow.yaml"
    d.write_text(SQRT)
    out = tmp_path / backend
    assert main(["run", str(d), "--out", str(out), "--on-fault", "warn", "--backend", backend]) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["backend"] == backend
    assert info["status"] == "ok" and info["faults"] == 50 and "q.out" in info["first_fault"]
    assert "warning: 50 recorded steps had NaN or Inf" in capsys.readouterr().err
    main(["run", str(d), "--out", str(tmp_path / "i"), "--on-fault", "warn", "--backend", "interpreted",
          "--quiet"])
    assert (out / "signals.csv").read_bytes() == (tmp_path / "i" / "signals.csv").read_bytes()


def test_the_finite_check_of_a_chunk_is_exact_also_when_its_sum_overflows():
    table = np.ones((4, 3, 5))
    assert driver._finite(table) and driver._finite(np.zeros((0, 3))) and driver._finite(np.array([[True, False]]))
    for bad in (np.nan, np.inf, -np.inf):
        t = table.copy()
        t[2, 1, 3] = bad
        assert not driver._finite(t)
    huge = np.full((3, 4), 1e308)  # every value finite, their sum not: looked at value by value
    with np.errstate(all="raise"):
        assert driver._finite(huge)
        huge[1, 2] = np.nan
        assert not driver._finite(huge)
