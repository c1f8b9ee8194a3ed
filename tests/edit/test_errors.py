"""A bad operation is refused with a located message naming it (counted from 1) and a hint,
never a traceback, and leaves every file's text as it was before the list."""
from __future__ import annotations

import pytest

from blockrun.engine.app.edit import Workspace, apply
from blockrun.engine.base.errors import DiagramError

CASES = [
    ({"op": "conect", "from": "x", "to": "kx"}, "unknown op 'conect'", "did you mean 'connect'?"),
    ({"from": "x", "to": "kx"}, "the operation has no 'op' field", "ops: set, add_block"),
    ("connect", "an operation must be a JSON object", ""),
    ({"op": "connect", "to": "kx"}, "missing field 'from'", "a connect op has: from, to"),
    ({"op": "connect", "from": "x", "to": "kx", "wire": 1}, "unknown field 'wire'", "fields: from, to"),
    ({"op": "connect", "from": "x", "to": "kx.x"}, "no input port 'x' on block 'kx' (a Gain)", "its inputs: in"),
    ({"op": "connect", "from": "x", "to": "kp.in"}, "no block 'kp'", "blocks: x, v, kx, kv, acc"),
    ({"op": "connect", "from": "x", "to": "kxx"}, "no block 'kxx'", "did you mean 'kx'?"),
    ({"op": "connect", "from": "xx", "to": "kx"}, "'from': no block 'xx'", "did you mean 'x'?"),
    ({"op": "connect", "from": "x.outt", "to": "kx"}, "'from': no output port 'outt' on block 'x' (an Integrator)",
     "did you mean 'out'?"),
    ({"op": "connect", "from": "x", "to": "acc"}, "block 'acc' has 2 inputs (in1, in2); say which", "e.g. 'acc.in1'"),
    ({"op": "connect", "from": "x-1", "to": "kx"}, "'from' must be a signal reference", ""),
    ({"op": "disconnect", "to": "acc.in3"}, "no input port 'in3' on block 'acc'", "did you mean 'in2'?"),
    ({"op": "set", "path": "params.w", "value": "2 *"}, "'params.w': '2 *' is not an expression", ""),
    ({"op": "set", "path": "params.w", "value": True}, "expected a number, an expression or a list", ""),
    ({"op": "set", "path": "blocks.kx.gian", "value": 1}, "no parameter 'gian' on block 'kx' (a Gain)",
     "did you mean 'gain'?"),
    ({"op": "set", "path": "blocks.kx.inputs", "value": ["x"]}, "wires are set with connect and disconnect", ""),
    ({"op": "set", "path": "simulation.solver", "value": "rk5"}, "unknown solver 'rk5'", "did you mean 'rk4'?"),
    ({"op": "set", "path": "simulation.tend", "value": 1}, "simulation settings are t_end, dt, solver",
     "did you mean 't_end'?"),
    ({"op": "set", "path": "record.x", "value": "v"}, "cannot set 'record.x'", ""),
    ({"op": "set", "path": "nope/params.w", "value": 1}, "no block 'nope'", ""),
    ({"op": "set", "path": "kx/params.w", "value": 1}, "'kx' is a Gain block, not a subsystem", ""),
    ({"op": "add_block", "name": "kx", "type": "Gain"}, "a block 'kx' already exists", ""),
    ({"op": "add_block", "name": "k x", "type": "Gain"}, "block name 'k x'", ""),
    ({"op": "add_block", "name": "k", "type": "Gian"}, "unknown block type 'Gian'", "did you mean 'Gain'?"),
    ({"op": "add_block", "name": "k", "type": "Gain", "params": {"gian": 1}}, "no parameter 'gian' on a Gain block",
     "did you mean 'gain'?"),
    ({"op": "add_block", "name": "k", "type": "Gain", "inputs": ["x", "v"]}, "2 inputs given, but the block has 1", ""),
    ({"op": "add_block", "name": "k", "type": "Sum", "params": {"signs": 2}}, "a Sum block's 'signs' is text", ""),
    ({"op": "delete_block", "name": "zz"}, "no block 'zz'", ""),
    ({"op": "rename_block", "name": "x", "new": "v"}, "a block 'v' already exists", ""),
    ({"op": "rename_block", "name": "x", "new": "1x"}, "block name '1x'", ""),
    ({"op": "move", "name": "x", "x": "left", "y": 0}, "'x' must be a finite number", ""),
    ({"op": "move", "name": "x/", "x": 0, "y": 0}, "has an empty part", ""),
]


@pytest.mark.parametrize("op, message, hint", CASES, ids=[c[1][:40] for c in CASES])
def test_a_bad_op_is_named_located_and_changes_nothing(mass_spring, op, message, hint):
    ws = Workspace(mass_spring)
    good = {"op": "set", "path": "params.w", "value": 3}
    with pytest.raises(DiagramError) as info:
        apply(ws, [good, op], source="EDITS.json")
    err = info.value
    name = f" ({op['op']})" if isinstance(op, dict) and "op" in op else ""
    assert err.message.startswith(f"op 2{name}: ") and message in err.message, err.format()
    assert hint in err.hint and str(err.loc) == "EDITS.json"
    assert [d.text for d in ws.docs.values()] == [d.original for d in ws.docs.values()]  # op 1 undone too


def test_the_edits_must_be_a_list(mass_spring):
    with pytest.raises(DiagramError, match="the edits must be a JSON list of operations"):
        apply(Workspace(mass_spring), {"op": "set"})


def test_an_invalid_result_is_reported_not_raised(mass_spring):
    ws = Workspace(mass_spring)
    result = apply(ws, [{"op": "disconnect", "to": "acc.in2"}])
    assert not result.valid and "input 'in2' is not connected" in result.error.message
    assert result.error.loc.file == str(mass_spring) and result.error.loc.line == 15
    assert result.changed == [str(mass_spring)]
