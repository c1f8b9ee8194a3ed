"""Compile is a pipeline of pure stages (issue #11 item 4): it writes nothing into the blocks
the elaborator made, the plan keeps no Diagram, and units are resolved at compile, a wire whose
units disagree being a located warning."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import Block, Port, PortShapes, Simulation, compile
from blockrun.engine.app.cli import main
from blockrun.engine.format.diagram import load, load_text
from blockrun.engine.plan.compiler import Plan, plan_from
from blockrun.engine.plan.elaborate import elaborate

ROOT = Path(__file__).resolve().parents[2]
SENSORS = ROOT / "diagrams" / "quad_fl_sensors.yaml"  # a GPS (its delay line depends on dt), filters, Mux
SHIPPED = sorted((ROOT / "diagrams").glob("*.yaml"))


def _state_of(blocks) -> dict:
    """Every flat block's attributes (by identity) and params (by value)."""
    return {fb.path: ({k: id(v) for k, v in vars(fb.block).items()}, fb.block.params.model_dump())
            for fb in blocks}


def test_compile_writes_nothing_into_the_blocks_the_elaborator_made() -> None:
    d = load(SENSORS)
    el = elaborate(d, {})
    before = _state_of(el.blocks)
    plan_from(d, [el], [{}])
    assert _state_of(el.blocks) == before  # before: in_shapes/out_shapes (every block), GPS._delay


def test_the_same_flat_blocks_compile_twice_to_the_same_plan() -> None:
    d = load(SENSORS)
    el = elaborate(d, {})
    fine = plan_from(d, [el], [{}], dt=0.0005, t_end=0.2)  # GPS: a longer delay line, another state
    again = plan_from(d, [el], [{}], dt=0.001, t_end=0.2)
    fresh = compile(d, dt=0.001, t_end=0.2)
    assert [nd.xd_shape for nd in fine.nodes] != [nd.xd_shape for nd in fresh.nodes]
    assert [nd.xd_shape for nd in again.nodes] == [nd.xd_shape for nd in fresh.nodes]
    runs = []
    for plan in (again, fresh):
        sim = Simulation(plan)
        sim.run()
        runs.append([sim.output(col) for col, _ in plan.record])
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)


def test_blocks_get_their_port_shapes_through_bind_not_attributes() -> None:
    plan = compile(load_text("blockrun: 1\nblocks:\n  c: {type: Constant, value: [1, 2, 3]}\n"
                             "  x: {type: Integrator, inputs: [c]}\n  k: {type: Gain, gain: 2, inputs: [x]}\n"))
    x = next(nd for nd in plan.nodes if nd.path == "x")
    assert (x.p.in_shapes, x.p.out_shapes, x.x_shape) == (((3,),), ((3,),), (3,))
    assert not hasattr(x.block, "in_shapes") and not hasattr(x.block, "out_shapes")


def test_a_block_written_for_attributes_set_by_compile_is_told_how_to_fix_it() -> None:
    with pytest.raises(TypeError, match=r"state_shape must have the signature \(self, p\).*p\.out_shapes"):
        class OldStyle(Block):
            """dx/dt = u (units: any)."""

            inputs = (Port("in", feedthrough=False),)
            outputs = (Port("out"),)

            def state_shape(self):
                return self.out_shapes[0]

            def derivative(self, t, u, x, xd, p):
                return u[0]
    with pytest.raises(TypeError, match=r"bind must have the signature \(self, values, n, dt, shapes\)"):
        class OldBind(Block):
            """y = u (units: any)."""

            outputs = (Port("out"),)

            def bind(self, values, n, dt):
                return super().bind(values, n, dt, PortShapes((), ((),)))


def test_the_plan_keeps_no_diagram_but_its_units_name_and_source() -> None:
    plan = compile(load(ROOT / "diagrams" / "quad_fl.yaml"))
    fields = {f.name for f in dataclasses.fields(Plan)}
    assert "diagram" not in fields and not any(hasattr(plan, n) for n in ("diagram", "spec"))
    assert (plan.name, plan.source) == ("quad_fl", str(ROOT / "diagrams" / "quad_fl.yaml"))
    assert plan.record_units["z"] == "m" and plan.record_units["omega1"] == "rad/s"
    by_name = {s.name: s.unit for s in plan.signals}
    assert by_name["quad.position"] == "m" and by_name["quad.rates"] == "rad/s"


MISMATCH = """\
blockrun: 1
name: mismatch
simulation: {t_end: 0.01, dt: 0.001}
blocks:
  clock: {type: Clock}
  pos: {type: Mux, n: 3, inputs: [clock, clock, clock]}
  baro: {type: Barometer, noise_std: 0, inputs: [pos]}
record: {alt: baro}
"""


def test_a_unit_mismatch_across_a_wire_is_a_located_warning(tmp_path: Path, capsys) -> None:
    path = tmp_path / "mismatch.yaml"
    path.write_text(MISMATCH)
    plan = compile(load(path))
    assert len(plan.warnings) == 1
    w = plan.warnings[0]
    assert (w.loc.file, w.loc.line, w.loc.col) == (str(path), 7, 50)  # the reference 'pos' in baro's inputs
    assert w.message == "unit mismatch: 'pos.out' is in s, but input 'position' of Barometer 'baro' expects m"
    assert "connect a signal in m, or convert this one" in w.hint
    assert main(["validate", str(path)]) == 0  # a warning, not an error
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:7:50: warning: unit mismatch: 'pos.out' is in s") and "hint:" in err


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_diagram_compiles_without_a_unit_warning(path: Path) -> None:
    assert compile(load(path)).warnings == ()
