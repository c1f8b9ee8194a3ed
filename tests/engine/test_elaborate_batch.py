"""A batch elaborates each structure once (engine/plan/elaborate.py `elaborate_batch`): the
instances after the first with the same override names share its wiring and re-validate only
the blocks whose params can differ. Whatever it shares, every instance must equal its own
full elaboration, block by block; these tests check that on every shipped diagram with each
of its params changed, and check what is shared where it should be."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import compile
from blockrun.engine.base.errors import DiagramError
from blockrun.engine.format.diagram import load, load_text
from blockrun.engine.plan.batchelab import elaborate_batch
from blockrun.engine.plan.elaborate import Elaborated, elaborate

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "diagrams").glob("*.yaml"))
SENSORS = ROOT / "diagrams" / "quad_fl_sensors.yaml"


def _assert_equal(got: Elaborated, want: Elaborated) -> None:
    assert [fb.path for fb in got.blocks] == [fb.path for fb in want.blocks]
    for a, b in zip(got.blocks, want.blocks):
        assert type(a.block) is type(b.block), a.path
        assert a.model == b.model, a.path
        assert (a.inputs, a.top_port) == (b.inputs, b.top_port), a.path
        assert a.block.input_ports() == b.block.input_ports(), a.path
        assert a.block.output_ports() == b.block.output_ports(), a.path
    assert [(c, ep) for c, ep, _ in got.record] == [(c, ep) for c, ep, _ in want.record]
    assert got.aliases == want.aliases
    assert list(got.params) == list(want.params)
    for name in want.params:
        np.testing.assert_array_equal(got.params[name], want.params[name], err_msg=name)


def _changed(value: np.ndarray) -> np.ndarray:
    """A float param's value moved by 10 % (and 0.01, for a zero)."""
    return np.asarray(value, dtype=float) * 1.1 + 0.01


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_instance_equals_its_own_elaboration_with_any_param_changed(path: Path) -> None:
    d = load(path)
    values = elaborate(d).params
    floats = [n for n, v in values.items()
              if np.asarray(v).dtype.kind == "f" and not np.all(np.asarray(v) == np.round(np.asarray(v)))]
    assert floats, "the diagram has float params to change"
    base = {n: np.asarray(values[n], dtype=float) for n in floats}
    instances = [dict(base)] + [{**base, n: _changed(values[n])} for n in floats]
    wanted, refused = [], {}
    for i, ov in enumerate(instances):
        try:
            wanted.append(elaborate(d, ov))
        except DiagramError as exc:
            refused[i] = str(exc)
            wanted.append(None)
    good = [ov for ov, w in zip(instances, wanted) if w is not None]
    for got, want in zip(elaborate_batch(d, good), [w for w in wanted if w is not None]):
        _assert_equal(got, want)
    for i, message in refused.items():  # a refused value: the same message as on its own
        with pytest.raises(DiagramError) as exc:
            elaborate_batch(d, [instances[0], instances[i]])
        assert str(exc.value) == message


def test_a_monte_carlo_draw_remakes_only_the_blocks_that_read_what_it_varies() -> None:
    d = load(SENSORS)
    draws = [{"m": "5.0", "imu.seed": "1"}, {"m": "5.2", "imu.seed": "2"}, {"m": "5.0", "imu.seed": "3"}]
    first, second, third = elaborate_batch(d, draws)
    for got, ov in zip((first, second, third), draws):
        _assert_equal(got, elaborate(d, ov))
    remade = {a.path for a, b in zip(first.blocks, second.blocks) if a is not b}
    # the plant and the controller's gains read m; the IMU its seed; nothing else changes
    assert {"quad", "imu", "controller.vertical.weight"} <= remade
    assert not remade & {"gps", "baro", "mag", "controller.horizontal.c_psi", "controller.attitude.p_phi"}
    assert {a.path for a, b in zip(first.blocks, third.blocks) if a is not b} == {"imu"}
    assert second.blocks[0].inputs is first.blocks[0].inputs  # the wiring is shared


TEXT = """\
blockrun: 1
params: {a: 2.0, n: 2}
blocks:
  sub:
    type: Subsystem
    params: {k: a * 3}
    inputs: [c]
    diagram:
      blockrun: 1
      params: {k: 1.0, kk: k * 2}
      blocks:
        u: {type: Inport}
        g: {type: Gain, gain: kk, inputs: [u]}
        h: {type: Gain, gain: 5, inputs: [u]}
        y: {type: Outport, inputs: [g]}
  c: {type: Constant, value: 1}
  s: {type: Sum, signs: "++", inputs: [c, sub]}
  m: {type: Mux, n: n, inputs: [c, s]}
"""


def test_subsystem_params_through_expressions_and_dotted_overrides() -> None:
    d = load_text(TEXT)
    cases = [{"a": 2.0, "sub.k": "a", "sub.h.gain": 5.0}, {"a": 4.0, "sub.k": "a", "sub.h.gain": 5.0},
             {"a": 4.0, "sub.k": "a * 2", "sub.h.gain": 5.0}, {"a": 4.0, "sub.k": "a * 2", "sub.h.gain": 6.0}]
    els = elaborate_batch(d, cases)
    for got, ov in zip(els, cases):
        _assert_equal(got, elaborate(d, ov))
    gain = [next(fb for fb in el.blocks if fb.path == "sub.g").model.gain for el in els]
    assert gain == [4.0, 8.0, 16.0, 16.0]
    h = [next(fb for fb in el.blocks if fb.path == "sub.h") for el in els]
    assert h[0] is h[1] is h[2] and h[3] is not h[2] and h[3].model.gain == 6.0


def test_a_param_that_changes_ports_is_elaborated_in_full() -> None:
    d = load_text(TEXT)
    with pytest.raises(DiagramError) as alone:
        elaborate(d, {"n": 3})
    with pytest.raises(DiagramError) as batch:
        elaborate_batch(d, [{"n": 2}, {"n": 3}])
    assert str(batch.value) == str(alone.value) and "not connected" in str(alone.value)


def test_overrides_of_other_names_are_elaborated_on_their_own() -> None:
    d = load_text(TEXT)
    cases = [{"a": 3.0}, {"sub.h.gain": 7.0}, {}, {"a": 3.0}]
    els = elaborate_batch(d, cases)
    for got, ov in zip(els, cases):
        _assert_equal(got, elaborate(d, ov))
    assert els[0] is els[3]  # identical overrides: one elaboration


def test_a_batch_plan_binds_each_instance_its_own_values() -> None:
    plan = compile(load(SENSORS), batch=[{"m": 5.0}, {"m": 5.5}, {"m": 5.0}], t_end=0.01)
    node = {nd.path: nd for nd in plan.nodes}
    np.testing.assert_array_equal(node["quad"].p.m, [5.0, 5.5, 5.0])
    np.testing.assert_array_equal(node["controller.vertical.weight"].p.gain, [5.0, 5.5, 5.0])
    np.testing.assert_array_equal(node["controller.attitude.p_phi"].p.gain, [node["controller.attitude.p_phi"].p.gain[0]] * 3)


@pytest.mark.parametrize("text", ["5.034558419206479", "2945652007910632", "1e-3", "5.", ".5", "0", "1e400",
                                  "12345678901234567890123", " 42 "])
def test_a_number_written_as_text_has_the_value_parsing_gives(text: str) -> None:
    from blockrun.engine.base import expr
    from blockrun.engine.model.params import Scope
    got = Scope({}).expression_value(text)
    want = expr.evaluate(expr.parse(text), {})
    assert type(got) is type(want) and got == want


CHAINED = """\
blockrun: 1
params: {a: 2.0, b: a * 2, c: 7.0}
blocks:
  c0: {type: Constant, value: 1}
  sub:
    type: Subsystem
    params: {k: b, j: c + 1}
    inputs: [c0]
    diagram:
      blockrun: 1
      params: {k: 1.0, j: 1.0, kk: k * 2, jj: j * 3}
      blocks:
        u: {type: Inport}
        g: {type: Gain, gain: kk, inputs: [u]}
        h: {type: Gain, gain: jj, inputs: [u]}
        e: {type: Gain, gain: jj + kk, inputs: [u]}
        f: {type: Gain, gain: jj * 2, inputs: [u]}
        inner:
          type: Subsystem
          params: {q: kk + 1, r: jj}
          inputs: [u]
          diagram:
            blockrun: 1
            params: {q: 0.0, r: 0.0}
            blocks:
              v: {type: Inport}
              gq: {type: Gain, gain: q, inputs: [v]}
              gr: {type: Gain, gain: r * 2, inputs: [v]}
              w: {type: Outport, inputs: [gq]}
        y: {type: Outport, inputs: [inner]}
  s: {type: Sum, signs: "++", inputs: [c0, sub]}
"""


def test_a_changed_param_remakes_what_depends_on_it_through_chains_and_subsystems() -> None:
    """Only what refers to `a`, directly or through b, the subsystem's k and kk, the nested
    subsystem's q, is evaluated and made again; values that cannot differ (c, j, jj, r, and the
    block expressions over them) are carried from the first instance."""
    d = load_text(CHAINED)
    cases = [{"a": "2.0"}, {"a": "3.0"}, {"a": "3.0 + 0"}, {"a": "5.0"}]
    els = elaborate_batch(d, cases)
    for got, ov in zip(els, cases):
        _assert_equal(got, elaborate(d, ov))
    gains = {fb.path: [fb2.model.gain for fb2 in (next(b for b in el.blocks if b.path == fb.path) for el in els)]
             for fb in els[0].blocks if fb.spec.type == "Gain"}
    assert gains["sub.g"] == [8.0, 12.0, 12.0, 20.0]
    assert gains["sub.e"] == [32.0, 36.0, 36.0, 44.0]
    assert gains["sub.inner.gq"] == [9.0, 13.0, 13.0, 21.0]
    assert gains["sub.h"] == [24.0] * 4 and gains["sub.f"] == gains["sub.inner.gr"] == [48.0] * 4
    for el in els[1:]:
        blocks = {fb.path: fb for fb in el.blocks}
        first = {fb.path: fb for fb in els[0].blocks}
        assert {p for p in blocks if blocks[p] is not first[p]} == {"sub.g", "sub.e", "sub.inner.gq"}
