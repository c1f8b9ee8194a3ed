"""The 'layout' section: read into Diagram.layout, ignored by simulation, in the JSON Schema.
(Its refusals are catalogue cases: tests/diagrams/bad/layout_*.yaml.)"""
from __future__ import annotations

import textwrap

import jsonschema
import numpy as np
import pytest

from blockrun.engine import Simulation, compile, load_text
from blockrun.engine.base.errors import DiagramError
from blockrun.engine.format.schema import diagram_schema
from blockrun.engine.format.yamlio import parse_yaml

BASE = textwrap.dedent("""\
    blockrun: 1
    simulation: {t_end: 0.1, dt: 0.01}
    blocks:
      x: {type: Integrator, initial: 1.0, inputs: [k]}
      k: {type: Gain, gain: -2, inputs: [x]}
    record: {x: x}
    """)
LAYOUT = "layout:\n  x: [120, 40.5]\n  k: [-10, 0]\n"


def test_layout_is_read_and_ignored_by_simulation():
    plain, laid_out = load_text(BASE), load_text(BASE + LAYOUT)
    assert plain.layout == {} and laid_out.layout == {"x": (120.0, 40.5), "k": (-10.0, 0.0)}
    runs = [Simulation(compile(d)).run() for d in (plain, laid_out)]
    assert np.array_equal(runs[0].table(0), runs[1].table(0))


def test_an_inline_subsystem_may_have_its_own_layout():
    text = textwrap.dedent("""\
        blockrun: 1
        blocks:
          c: {type: Constant, value: 1.0}
          s:
            type: Subsystem
            diagram: {blockrun: 1, blocks: {u: {type: Inport}, y: {type: Outport, inputs: [u]}},
                      layout: {u: [0, 0], y: [100, 0]}}
            inputs: [c]
        """)
    assert load_text(text).blocks["s"].sub.layout == {"u": (0.0, 0.0), "y": (100.0, 0.0)}


@pytest.mark.parametrize("entry, message", [
    ("  x: [1, .inf]", "must be a position [x, y] of two finite numbers, not [1, inf]"),
    ("  x: [true, 2]", "not [True, 2]"),
    ("  x: 3", "not a number"),
    ("  q: [1, 2]", "'layout' names block 'q'"),
])
def test_a_bad_layout_entry_is_located(entry, message):
    with pytest.raises(DiagramError) as info:
        load_text(BASE + "layout:\n" + entry + "\n")
    assert message in info.value.message and info.value.loc.line == 8


def test_the_schema_knows_layout():
    schema = diagram_schema()
    jsonschema.validate(parse_yaml(BASE + LAYOUT), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(parse_yaml(BASE + "layout:\n  x: [1, 2, 3]\n"), schema)
