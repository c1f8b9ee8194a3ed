"""`blockrun edit DIAGRAM --apply EDITS.json [--allow-invalid]` and `blockrun edit` alone."""
from __future__ import annotations

import json

from blockrun.engine.app.cli import main


def _edits(tmp_path, ops, text=None):
    path = tmp_path / "edits.json"
    path.write_text(text if text is not None else json.dumps(ops, indent=1))
    return str(path)


def test_a_one_param_edit_is_saved_and_validated(mass_spring, tmp_path, capsys):
    before = mass_spring.read_text()
    code = main(["edit", str(mass_spring), "--apply", _edits(tmp_path, [{"op": "set", "path": "params.w",
                                                                          "value": "3.0"}])])
    out = capsys.readouterr().out
    assert code == 0 and f"{mass_spring}: ok (5 blocks" in out and "backup in" in out
    assert mass_spring.read_text() == before.replace("  w: 2.0\n", "  w: 3.0\n")


def test_an_empty_list_leaves_the_file_byte_identical(mass_spring, tmp_path, capsys):
    data, mtime = mass_spring.read_bytes(), mass_spring.stat().st_mtime_ns
    assert main(["edit", str(mass_spring), "--apply", _edits(tmp_path, [])]) == 0
    assert "0 edits, no file changed" in capsys.readouterr().out
    assert mass_spring.read_bytes() == data and mass_spring.stat().st_mtime_ns == mtime


def test_an_invalid_result_leaves_the_file_untouched(mass_spring, tmp_path, capsys):
    data = mass_spring.read_bytes()
    edits = _edits(tmp_path, [{"op": "disconnect", "to": "acc.in2"}])
    assert main(["edit", str(mass_spring), "--apply", edits]) == 2
    err = capsys.readouterr().err
    assert f"{mass_spring}:15:41: error: acc: input 'in2' is not connected" in err
    assert "nothing was saved (--allow-invalid saves it anyway)" in err
    assert mass_spring.read_bytes() == data
    assert main(["edit", str(mass_spring), "--apply", edits, "--allow-invalid"]) == 2
    assert "saved (INVALID" in capsys.readouterr().out
    assert "inputs: [kx]}" in mass_spring.read_text()


def test_a_bad_op_is_located_in_the_edits_file(mass_spring, tmp_path, capsys):
    data = mass_spring.read_bytes()
    ops = [{"op": "set", "path": "params.w", "value": 3}, {"op": "move", "name": "x", "x": 1, "y": 2},
           {"op": "connect", "from": "x", "to": "kx.x"}]
    edits = _edits(tmp_path, ops)
    assert main(["edit", str(mass_spring), "--apply", edits]) == 2
    err = capsys.readouterr().err
    starts = [i + 1 for i, text in enumerate(json.dumps(ops, indent=1).splitlines()) if text == " {"]
    assert err == (f"{edits}:{starts[2]}:2: error: op 3 (connect): no input port 'x' on block 'kx' (a Gain)\n"
                   "  hint: its inputs: in\n")
    assert mass_spring.read_bytes() == data


def test_the_op_location_is_its_line_and_column(mass_spring, tmp_path, capsys):
    edits = _edits(tmp_path, None, text='[\n  {"op": "set", "path": "params.w", "value": 3},\n'
                                        '  {"op": "conect"}\n]\n')
    assert main(["edit", str(mass_spring), "--apply", edits]) == 2
    assert capsys.readouterr().err == (f"{edits}:3:3: error: op 2 (conect): unknown op 'conect'\n"
                                       "  hint: did you mean 'connect'?\n")


def test_bad_json_is_located(mass_spring, tmp_path, capsys):
    edits = _edits(tmp_path, None, text='[{"op": "set",\n  "path": }]')
    assert main(["edit", str(mass_spring), "--apply", edits]) == 2
    assert capsys.readouterr().err.startswith(f"{edits}:2:11: error: invalid JSON: Expecting value")


def test_a_missing_edits_file_is_an_error(mass_spring, tmp_path, capsys):
    assert main(["edit", str(mass_spring), "--apply", str(tmp_path / "none.json")]) == 2
    assert "none.json: error: file not found" in capsys.readouterr().err


def test_record_ops_from_the_command_line(mass_spring, tmp_path, capsys):
    before = mass_spring.read_text()
    edits = _edits(tmp_path, [{"op": "record_add", "signal": "acc", "as": "a", "unit": "m/s^2"},
                              {"op": "record_move", "column": "a", "to": 0},
                              {"op": "record_remove", "column": "x"}])
    assert main(["edit", str(mass_spring), "--apply", edits]) == 0
    assert mass_spring.read_text() == before.replace("record:\n  x: x\n  v: v.out\n",
                                                     "record:\n  a: {signal: acc, unit: m/s^2}\n  v: v.out\n")
    capsys.readouterr()
    bad = _edits(tmp_path, [{"op": "record_remove", "column": "nope"}])
    assert main(["edit", str(mass_spring), "--apply", bad]) == 2
    assert "edits.json:2:2: error: op 1 (record_remove): no record column 'nope'" in capsys.readouterr().err
