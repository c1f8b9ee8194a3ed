"""Each operation changes exactly the lines it must (asserted on difflib's output), and the
edited diagram validates and runs."""
from __future__ import annotations

import textwrap

from .conftest import edit_and_save, runs

BLOCK_STYLE = """\
# a diagram written in block style
blockrun: 1
name: block_style
blocks:
  src:
    type: Constant
    value: 1.0   # the source
  g:
    type: Gain
    gain: 2
    inputs:
      - src

record: [g, src.out]
plots:
  p:
    panels:
      - {signals: [g, src.out], unit: m}
# the end
"""


def test_set_a_param_is_a_one_line_change(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [{"op": "set", "path": "params.k1_z", "value": "3.0"}])
    assert changes == {top: (["  k1_z: 2.0"], ["  k1_z: 3.0"])}
    runs(top, tmp_path)


def test_set_simulation_and_block_params_in_flow_mappings(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [{"op": "set", "path": "simulation.dt", "value": "2e-3"},
                                  {"op": "set", "path": "blocks.motor1.tc", "value": 0.2},
                                  {"op": "set", "path": "blocks.controller.params.k1_z", "value": "k1_z * 2"}])
    removed, added = changes[top]
    assert removed == ["simulation: {t_end: 25.0, dt: 1.0e-3, solver: rk4}",
                       "             k1_z: k1_z, k2_z: k2_z, k1_phi: k1_phi, k2_phi: k2_phi, k1_theta: k1_theta,",
                       "  motor1: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: tc, initial: omega0, "
                       "inputs: [u.out1]}"]
    assert added == ["simulation: {t_end: 25.0, dt: 2e-3, solver: rk4}",
                     "             k1_z: k1_z * 2, k2_z: k2_z, k1_phi: k1_phi, k2_phi: k2_phi, k1_theta: k1_theta,",
                     "  motor1: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: 0.2, initial: omega0, "
                     "inputs: [u.out1]}"]
    runs(top, tmp_path)


def test_set_inside_a_subsystem_edits_the_subsystem_file(shipped, tmp_path):
    top, vertical = shipped / "quad_fl.yaml", shipped / "quad_fl" / "vertical.yaml"
    changes = edit_and_save(top, [{"op": "set", "path": "controller/vertical/blocks.p_z.gain", "value": "2*k1_z"}])
    assert changes == {vertical: (["  p_z:     {type: Gain, gain: k1_z, inputs: [e_z]}"],
                                  ["  p_z:     {type: Gain, gain: 2*k1_z, inputs: [e_z]}"])}
    runs(top, tmp_path)


def test_set_adds_what_is_missing_where_it_belongs(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text(BLOCK_STYLE)
    changes = edit_and_save(path, [{"op": "set", "path": "params.w", "value": "pi/2"},
                                   {"op": "set", "path": "simulation.t_end", "value": 2},
                                   {"op": "set", "path": "blocks.g.gain", "value": "w"},
                                   {"op": "set", "path": "blocks.src.value", "value": None}])
    assert changes == {path: (["    value: 1.0   # the source", "    gain: 2"],
                              ["params:", "  w: pi/2", "simulation: {t_end: 2}", "    gain: w"])}
    assert path.read_text().splitlines()[3:6] == ["params:", "  w: pi/2", "simulation: {t_end: 2}"]
    runs(path, tmp_path)


def test_set_keeps_the_quotes_of_the_value_it_replaces(mass_spring):
    changes = edit_and_save(mass_spring, [{"op": "set", "path": "blocks.acc.signs", "value": "+-"},
                                          {"op": "set", "path": "params.w", "value": "0x10"}])
    assert changes[mass_spring] == (["  w: 2.0", '  acc: {type: Sum, signs: "++", inputs: [kx, kv]}'],
                                    ["  w: 0x10", '  acc: {type: Sum, signs: "+-", inputs: [kx, kv]}'])


def test_add_block_in_the_style_and_alignment_of_its_siblings(mass_spring, tmp_path):
    changes = edit_and_save(mass_spring, [
        {"op": "add_block", "name": "kk", "type": "Gain", "params": {"gain": "-2"}, "inputs": ["x"]},
        {"op": "add_block", "name": "hold", "type": "Sum", "params": {"signs": "+-"}, "inputs": {"in1": "x", "in2": "kk"}}])
    assert changes == {mass_spring: ([], ["  kk:  {type: Gain, gain: -2, inputs: [x]}",
                                          '  hold: {type: Sum, signs: +-, inputs: {in1: x, in2: kk}}'])}
    runs(mass_spring, tmp_path)


def test_add_block_in_block_style(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text(BLOCK_STYLE)
    changes = edit_and_save(path, [{"op": "add_block", "name": "h", "type": "Gain", "params": {"gain": 3},
                                    "inputs": ["g"]}])
    assert changes == {path: ([], ["  h:", "    type: Gain", "    gain: 3", "    inputs: [g]"])}
    assert path.read_text().splitlines()[12:16] == ["  h:", "    type: Gain", "    gain: 3", "    inputs: [g]"]
    runs(path, tmp_path)


def test_connect_replaces_or_appends_in_the_form_the_inputs_have(mass_spring, tmp_path):
    changes = edit_and_save(mass_spring, [{"op": "connect", "from": "v", "to": "kx"},
                                          {"op": "set", "path": "blocks.acc.signs", "value": "+++"},
                                          {"op": "connect", "from": "x.out", "to": "acc.in3"}])
    assert changes[mass_spring] == (["  kx:  {type: Gain, gain: -w**2, inputs: [x]}",
                                     '  acc: {type: Sum, signs: "++", inputs: [kx, kv]}'],
                                    ["  kx:  {type: Gain, gain: -w**2, inputs: [v]}",
                                     '  acc: {type: Sum, signs: "+++", inputs: [kx, kv, x.out]}'])
    runs(mass_spring, tmp_path)


def test_connect_to_a_mapping_and_into_a_subsystem(shipped, tmp_path):
    top, controller = shipped / "quad_fl.yaml", shipped / "quad_fl" / "controller.yaml"
    changes = edit_and_save(top, [{"op": "connect", "from": "pos.out2", "to": "controller/vertical.z"}])
    assert changes == {controller: (
        ["    inputs: {z: pos.out3, vz: vel.out3, z_d: sticks.z_d, z_dot_d: sticks.z_dot_d, speed: speed,"],
        ["    inputs: {z: pos.out2, vz: vel.out3, z_d: sticks.z_d, z_dot_d: sticks.z_dot_d, speed: speed,"])}
    runs(top, tmp_path)


def test_disconnect_then_connect_a_middle_port_writes_a_mapping(mass_spring, tmp_path):
    changes = edit_and_save(mass_spring, [{"op": "disconnect", "to": "acc.in1"},
                                          {"op": "connect", "from": "x", "to": "acc.in1"}])
    assert changes[mass_spring] == (['  acc: {type: Sum, signs: "++", inputs: [kx, kv]}'],
                                    ['  acc: {type: Sum, signs: "++", inputs: {in2: kv, in1: x}}'])
    runs(mass_spring, tmp_path)


def test_delete_block_takes_its_record_columns_and_plots_along(shipped, tmp_path):
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [{"op": "delete_block", "name": "pos"}])
    removed, added = changes[top]
    assert added == []
    assert removed[:4] == ["  pos: {type: Demux, n: 3, inputs: [quad.position]}",
                           "  x: pos.out1", "  y: pos.out2", "  z: pos.out3"]
    assert "  position:" in removed and "  top_view:" in removed and "  trajectory:" in removed
    assert len(removed) == 4 + 5 + 13  # the block, its 3 columns, 'position' (5 lines), top_view and trajectory
    runs(top, tmp_path)


def test_delete_an_outport_drops_the_commanded_trace(shipped, tmp_path):
    top, controller = shipped / "quad_fl.yaml", shipped / "quad_fl" / "controller.yaml"
    # others: leave (quad_fl_sensors.yaml records controller.z_d too: tests/edit/test_shared_delete.py)
    changes = edit_and_save(top, [{"op": "delete_block", "name": "controller/z_d", "others": "leave"}])
    assert changes == {
        controller: (["  z_d:        {type: Outport, inputs: [sticks.z_d]}"], []),
        top: (["  z_d: {signal: controller.z_d, unit: m}",
               "      - {signals: [z], commanded: [z_d], label: altitude z, unit: m}"],
              ["      - {signals: [z], label: altitude z, unit: m}"])}
    runs(top, tmp_path)


def test_rename_block_updates_every_reference(mass_spring, tmp_path):
    changes = edit_and_save(mass_spring, [{"op": "rename_block", "name": "v", "new": "vel"},
                                          {"op": "move", "name": "vel", "x": 1, "y": 2},
                                          {"op": "rename_block", "name": "vel", "new": "speed"}])
    assert changes[mass_spring] == (
        ["  x:   {type: Integrator, initial: 1.0, inputs: [v]}", "  v:   {type: Integrator, initial: 0.0, inputs: [acc]}",
         "  kv:  {type: Gain, gain: -c, inputs: [v]}", "  v: v.out"],
        ["  x:   {type: Integrator, initial: 1.0, inputs: [speed]}",
         "  speed: {type: Integrator, initial: 0.0, inputs: [acc]}",
         "  kv:  {type: Gain, gain: -c, inputs: [speed]}", "  v: speed.out", "layout:", "  speed: [1, 2]"])
    runs(mass_spring, tmp_path)


def test_rename_inside_subsystems_follows_into_the_parents(shipped, tmp_path):
    top, controller, vertical = shipped / "quad_fl.yaml", shipped / "quad_fl" / "controller.yaml", \
        shipped / "quad_fl" / "vertical.yaml"
    changes = edit_and_save(top, [{"op": "rename_block", "name": "controller/z_d", "new": "altitude_d",
                                   "others": "leave"},   # quad_fl_sensors.yaml records it too
                                  {"op": "rename_block", "name": "controller/vertical/thrust", "new": "T"},
                                  {"op": "rename_block", "name": "controller/vertical/z", "new": "height"}])
    assert changes[top] == (["  z_d: {signal: controller.z_d, unit: m}"],
                            ["  z_d: {signal: controller.altitude_d, unit: m}"])
    removed, added = changes[controller]
    assert [line.split("{")[0] for line in added] == ["    inputs: ", "    inputs: ", "  altitude_d: ", "  thrust:     "]
    assert "inputs: {height: pos.out3, vz: vel.out3" in added[0] and "{thrust: vertical.T," in added[1]
    assert changes[vertical] == (["  z:       {type: Inport}", '  e_z:     {type: Sum, signs: "+-", inputs: [z_d, z]}',
                                  "  thrust:  {type: Outport, inputs: [t_star]}"],
                                 ["  height:  {type: Inport}", '  e_z:     {type: Sum, signs: "+-", inputs: [z_d, height]}',
                                  "  T:       {type: Outport, inputs: [t_star]}"])
    runs(top, tmp_path)


def test_rename_follows_list_record_columns_into_plots(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text(BLOCK_STYLE)
    changes = edit_and_save(path, [{"op": "rename_block", "name": "src", "new": "source"}])
    assert changes[path] == (["  src:", "      - src", "record: [g, src.out]",
                              "      - {signals: [g, src.out], unit: m}"],
                             ["  source:", "      - source", "record: [g, source.out]",
                              "      - {signals: [g, source.out], unit: m}"])


def test_move_writes_a_layout_section_at_the_end(shipped, tmp_path):
    top, vertical = shipped / "quad_fl.yaml", shipped / "quad_fl" / "vertical.yaml"
    edit_and_save(top, [{"op": "move", "name": "quad", "x": 400, "y": 120.5},
                        {"op": "move", "name": "controller/vertical/p_z", "x": 10, "y": 20}])
    changes = edit_and_save(top, [{"op": "move", "name": "quad", "x": 420, "y": 120.5},
                                  {"op": "move", "name": "joystick", "x": 0, "y": 0}])
    assert changes == {top: (["  quad: [400, 120.5]"], ["  quad: [420, 120.5]", "  joystick: [0, 0]"])}
    assert top.read_text().endswith("    unit: m\nlayout:\n  quad: [420, 120.5]\n  joystick: [0, 0]\n")
    assert vertical.read_text().endswith("  a3_star: {type: Outport, inputs: [a3]}\nlayout:\n  p_z: [10, 20]\n")
    runs(top, tmp_path)


def test_an_inline_subsystem_is_edited_in_its_parents_file(tmp_path, diagram_text):
    path = tmp_path / "inline.yaml"
    path.write_text(textwrap.dedent("""\
        blockrun: 1
        blocks:
          c: {type: Constant, value: 1.0}
          sub:
            type: Subsystem
            diagram:
              blockrun: 1
              blocks:
                u: {type: Inport}
                g: {type: Gain, gain: 2.0, inputs: [u]}
                y: {type: Outport, inputs: [g]}
            inputs: [c]
        record: {y: sub.y, inner: sub.g.out}
        """))
    changes = edit_and_save(path, [{"op": "set", "path": "sub/blocks.g.gain", "value": 4},
                                   {"op": "move", "name": "sub/g", "x": 5, "y": 6},
                                   {"op": "rename_block", "name": "sub/y", "new": "out"},
                                   {"op": "rename_block", "name": "sub/g", "new": "k"}])
    assert changes[path] == (["        g: {type: Gain, gain: 2.0, inputs: [u]}", "        y: {type: Outport, inputs: [g]}",
                              "record: {y: sub.y, inner: sub.g.out}"],
                             ["        k: {type: Gain, gain: 4, inputs: [u]}", "        out: {type: Outport, inputs: [k]}",
                              "      layout:", "        k: [5, 6]", "record: {y: sub.out, inner: sub.k.out}"])
    runs(path, tmp_path)


def test_null_removes_an_entry_and_the_section_it_empties(tmp_path, shipped):
    path = tmp_path / "b.yaml"
    path.write_text(BLOCK_STYLE)
    assert edit_and_save(path, [{"op": "set", "path": "params.w", "value": 2},
                                {"op": "set", "path": "simulation.dt", "value": "1e-3"},
                                {"op": "set", "path": "params.w", "value": None},
                                {"op": "set", "path": "simulation.dt", "value": None}]) == {}
    assert path.read_text() == BLOCK_STYLE
    top = shipped / "quad_fl.yaml"
    changes = edit_and_save(top, [{"op": "set", "path": "blocks.quad.kd", "value": None}])  # kd has a default
    assert changes == {top: (["         kd: kd, inputs: [rotor_speeds]}"], ["         inputs: [rotor_speeds]}"])}


def test_delete_block_drops_the_metrics_of_its_columns(mass_spring, tmp_path):
    mass_spring.write_text(mass_spring.read_text() + "metrics:\n  peak: max(x)\n  v_end: final(v)\n")
    changes = edit_and_save(mass_spring, [{"op": "disconnect", "to": "kx"}, {"op": "connect", "from": "v", "to": "kx"},
                                          {"op": "disconnect", "to": "v"}, {"op": "connect", "from": "kx", "to": "v"},
                                          {"op": "delete_block", "name": "x"}])
    removed, added = changes[mass_spring]
    assert removed == ["  x:   {type: Integrator, initial: 1.0, inputs: [v]}",
                       "  v:   {type: Integrator, initial: 0.0, inputs: [acc]}",
                       "  kx:  {type: Gain, gain: -w**2, inputs: [x]}", "  x: x", "  peak: max(x)"]
    assert added == ["  v:   {type: Integrator, initial: 0.0, inputs: [kx]}", "  kx:  {type: Gain, gain: -w**2, inputs: [v]}"]
    runs(mass_spring, tmp_path)
