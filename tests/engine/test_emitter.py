"""The block author's Emitter (engine/plan/emitter.py): cells of constants, locals, outputs; and
only an output may be written by hand."""
from __future__ import annotations

import numpy as np
import pytest

from blockrun.engine import Block, Port
from blockrun.engine.plan.codegen import _Generator, generate
from blockrun.engine.plan.compiler import compile
from blockrun.engine.format.diagram import load_text
from blockrun.engine.plan.emitter import Emitter


class _Writer:
    """The three things an Emitter asks of the code generator, recorded."""

    def __init__(self, batch: bool) -> None:
        self.batch, self.lines, self.columns = batch, [], []

    def constant(self, column):
        self.columns.append(np.asarray(column).tolist())
        return f"c{len(self.columns)}"

    def fresh(self):
        return f"_v{len(self.lines) + 1}"

    def emit(self, code):
        self.lines.append(code)


def test_cells_are_one_per_element_row_major_and_columns_over_the_batch():
    w = _Writer(batch=True)
    e = Emitter(w, "_t2")
    table = np.array([[[1.0, 2.0], [3.0, 4.0]], [[5.0, 6.0], [7.0, 8.0]]])   # (N=2, 2, 2)
    assert e.cells(table) == ["c1", "c2", "c3", "c4"]
    assert w.columns == [[1.0, 5.0], [2.0, 6.0], [3.0, 7.0], [4.0, 8.0]]   # instance-wise columns
    assert e.t == "_t2" and e.batch


def test_let_writes_one_assignment_and_out_keeps_the_cells():
    w = _Writer(batch=False)
    e = Emitter(w, "t")
    k = e.let("(0 if t < 1.0 else 1)")
    assert w.lines == [f"{k} = (0 if t < 1.0 else 1)"]
    e.out(1, (k,))
    assert e.results == {"out1": [k]}


def test_the_generator_gives_literals_for_uniform_columns():
    plan = compile(load_text("blockrun: 1\nblocks:\n  c: {type: Constant, value: 1.0}\n"))
    e = Emitter(_Generator(plan, batch=False), "t")
    assert e.cells(np.array([[0.5, 2.0]])) == ["0.5", "2.0"]


def test_a_hand_written_timeline_runs_like_its_numpy_method():
    text = ("blockrun: 1\nsimulation: {t_end: 0.5, dt: 0.1}\nblocks:\n"
            "  tl: {type: Timeline, times: [0.0, 0.2, 0.35], values: [1.0, 3.0, -2.0], interpolation: linear}\n"
            "  y: {type: Outport, inputs: [tl]}\nrecord: {y: tl}\n")
    plan = compile(load_text(text))
    code = generate(plan)
    # the hand-written search (sources.count_le), written to a local through e.let
    assert "_v1 = ((0 if t < 0.0 else 1) if t < 0.2 else (2 if t < 0.35 else 3))" in code.source
    from blockrun.engine.backends.fused import FusedSimulation
    from blockrun.engine.backends.simulation import Simulation
    assert np.array_equal(FusedSimulation(plan).run()["y"], Simulation(plan).run()["y"])


@pytest.mark.parametrize("method", ["emit_derivative", "emit_update", "emit_project"])
def test_only_an_output_may_be_written_by_hand(method):
    def body(self, e, p):
        return NotImplemented

    with pytest.raises(TypeError, match=f"defines {method}: only an output is written by hand"):
        type("HandWritten", (Block,), {"__doc__": "y = u (units: any).", "not_traced": "a search",
                                       "inputs": (Port("in"),), "outputs": (Port("out"),),
                                       "output": lambda self, t, u, x, xd, p: u[0], method: body})
