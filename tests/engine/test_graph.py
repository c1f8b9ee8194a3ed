"""Pictures of a diagram: every block and every wire is in the DOT and Mermaid text (parsed back),
subsystems are boxes or (expanded) clusters, and `blockrun graph` renders or falls back to DOT."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

from blockrun.engine.output import graph, picture
from blockrun.engine.output.dot import to_dot
from blockrun.engine.output.mermaid import to_mermaid
from blockrun.engine import load, load_text
from blockrun.engine.app.cli import main
from blockrun.engine.plan.elaborate import elaborate

ROOT = Path(__file__).resolve().parents[2]
MASS = ROOT / "diagrams" / "mass_spring.yaml"
QUAD = ROOT / "diagrams" / "quad_fl.yaml"

_NODE = re.compile(r'^\s*"([^"]+)" \[label=', re.M)
_EDGE = re.compile(r'^\s*"([^"]+)"(?::"o_([^"]+)")?(?::([nsew]))? -> "([^"]+)"(?::"i_([^"]+)")?(?::([nsew]))?'
                   r'(?: \[(.*)\])?;$', re.M)
_TURN = ":feedback"     # the id of the point a feedback wire turns at ends so
_CLUSTER = re.compile(r'subgraph "cluster_([^"]+)"')
_MNODE = re.compile(r'^\s*(n_\w+)(?:\[\[|\[|\(\[)"(.*?)"(?:\]\]|\]|\]\))$', re.M)
_MEDGE = re.compile(r'^\s*(n_\w+) (-->|-\.->)(?:\|"(.*?)"\|)? (n_\w+)$', re.M)   # -.-> : feedback


def dot_edges(text):
    """The wires of DOT text as (source, port, destination, port), and the set of those drawn as
    feedback (two DOT edges through the point where the wire turns, joined back into one here)."""
    lines = _EDGE.findall(text)
    assert text.count(" -> ") == len(lines), "an edge line the test cannot parse"
    into_turn = {dst: (src, sport) for src, sport, _, dst, _, _, _ in lines if dst.endswith(_TURN)}
    edges, feedback = [], set()
    for src, sport, _, dst, dport, _, _ in lines:
        if dst.endswith(_TURN):
            continue
        if src.endswith(_TURN):
            src, sport = into_turn.pop(src)
            feedback.add((src, sport, dst, dport))
        edges.append((src, sport, dst, dport))
    assert not into_turn, "a feedback wire that never reaches its input"
    return edges, feedback


def dot_of(d, expand=False):
    text = to_dot(graph.build_graph(d, expand))
    nodes = _NODE.findall(text)
    edges, _ = dot_edges(text)
    return text, nodes, edges


# the wires of mass_spring.yaml, written out from the YAML: (source, port, destination, port)
MASS_WIRES = {("v", "out", "x", "in"), ("acc", "out", "v", "in"), ("x", "out", "kx", "in"),
              ("v", "out", "kv", "in"), ("kx", "out", "acc", "in1"), ("kv", "out", "acc", "in2")}


def test_dot_has_every_block_and_every_wire():
    text, nodes, edges = dot_of(load(MASS))
    assert nodes == ["x", "v", "kx", "kv", "acc"]
    assert len(edges) == 6 and set(edges) == MASS_WIRES
    assert "<I>Integrator</I>" in text and "gain = -w**2" in text     # type and params as written
    assert 'PORT="i_in1"' in text and 'PORT="i_in2"' in text and 'PORT="o_out"' in text
    assert text.startswith('digraph "mass_spring" {') and "rankdir=LR" in text


def test_mermaid_has_every_block_and_every_wire():
    text = to_mermaid(graph.build_graph(load(MASS)))
    assert text.startswith("flowchart LR\n")
    nodes = {m[0]: m[1] for m in _MNODE.findall(text)}
    assert list(nodes) == ["n_x", "n_v", "n_kx", "n_kv", "n_acc"]
    assert nodes["n_acc"] == "<b>acc</b><br/><i>Sum</i><br/>signs = ++"
    edges = {(a[2:], *label.split(" → "), b[2:]) for a, _, label, b in _MEDGE.findall(text)}
    assert edges == {(s, sp, dp, d) for s, sp, d, dp in MASS_WIRES}
    assert len(_MEDGE.findall(text)) == 6


def yaml_wires(d) -> set[tuple[str, str]]:
    """(destination block, destination port) of every input written at the top level."""
    out = set()
    for name, spec in d.blocks.items():
        if spec.inputs is None:
            continue
        if isinstance(spec.inputs, dict):
            out |= {(name, port) for port in spec.inputs}
        else:
            ports = ([n for n, s in spec.sub.blocks.items() if s.type == "Inport"] if spec.sub else
                     [p.name for p in next(fb for fb in elaborate(d).blocks if fb.path == name).block.input_ports()])
            out |= {(name, port) for port, _ in zip(ports, spec.inputs)}
    return out


def test_quad_fl_collapsed_draws_the_controller_as_one_box():
    d = load(QUAD)
    text, nodes, edges = dot_of(d)
    assert nodes == list(d.blocks)                       # the 16 top-level blocks, nothing inside
    assert not _CLUSTER.findall(text)
    assert {(e[2], e[3]) for e in edges} == yaml_wires(d)
    assert len(edges) == sum(len(s.inputs) for s in d.blocks.values() if s.inputs)
    # the box has the controller's Inport and Outport names as ports
    assert ("joystick", "left_x", "controller", "left_x") in edges
    assert ("rotor_speeds", "out", "controller", "omega") in edges
    assert ("controller", "u", "u", "in") in edges
    assert ("quad", "angles", "attitude_sensor", "angles") in edges
    assert "quad_fl/controller.yaml" in text


def test_quad_fl_expanded_has_clusters_and_every_block_inside():
    d = load(QUAD)
    text, nodes, edges = dot_of(d, expand=True)
    assert set(_CLUSTER.findall(text)) == {"controller", "controller.sticks", "controller.vertical",
                                           "controller.horizontal", "controller.attitude",
                                           "controller.rotors", "controller.voltages"}
    flat = elaborate(d).blocks
    assert {fb.path for fb in flat} <= set(nodes)
    assert "controller.vertical.t_star" in nodes and "controller.vertical.thrust" in nodes   # an Outport


def walk_back(edges_into: dict, node: str, port: str | None) -> tuple[str, str]:
    """Follow a wire back through subsystem interface nodes (no ports) to a block's output."""
    src, sport = edges_into[(node, port)]
    while sport is None:
        src, sport = edges_into[(src, None)]
    return src, sport


def test_expanded_wires_through_interfaces_are_the_compiled_connections():
    d = load(QUAD)
    _, _, edges = dot_of(d, expand=True)
    edges_into = {}
    for src, sport, dst, dport in edges:
        key = (dst, dport or None)
        assert key not in edges_into, f"two wires into {key}"
        edges_into[key] = (src, sport or None)
    for fb in elaborate(d).blocks:
        for port, endpoint in zip(fb.block.input_ports(), fb.inputs):
            assert walk_back(edges_into, fb.path, port.name) == endpoint, (fb.path, port.name)


def test_a_reference_into_a_collapsed_subsystem_is_labelled():
    text = """\
blockrun: 1
blocks:
  sub:
    type: Subsystem
    diagram:
      blockrun: 1
      blocks:
        u: {type: Inport}
        g: {type: Gain, gain: 2.0, inputs: [u]}
        y: {type: Outport, inputs: [g]}
    inputs: [c]
  c: {type: Constant, value: 1.0}
  end: {type: Gain, gain: 3.0, inputs: [sub.g.out]}
  subgraph: {type: Gain, gain: 3.0, inputs: [sub]}
"""
    d = load_text(text)
    dot, nodes, edges = dot_of(d)
    assert nodes == ["sub", "c", "end", "subgraph"]
    assert set(edges) == {("c", "out", "sub", "u"), ("sub", "", "end", "in"), ("sub", "y", "subgraph", "in")}
    assert '"sub" -> "end":"i_in":w [label="g.out"];' in dot
    mermaid = to_mermaid(graph.build_graph(d))
    assert "  n_sub -->|\"g.out → in\"| n_end" in mermaid       # ids never clash with Mermaid keywords
    assert "n_subgraph" in mermaid and "\n  end\n" not in mermaid
    _, _, expanded = dot_of(d, expand=True)
    assert ("sub.g", "out", "end", "in") in expanded and ("sub.y", "", "subgraph", "in") in expanded
    assert ("c", "out", "sub.u", "") in expanded


def test_labels_are_escaped():
    d = load_text('blockrun: 1\nblocks:\n  a: {type: Constant, value: 1.0}\n'
                  '  e: {type: Expression, expression: "a < 1 and a > 0", ports: [a], inputs: [a]}\n')
    dot = to_dot(graph.build_graph(d))
    assert "expression = a &lt; 1 and a &gt; 0" in dot
    assert "expression = a #lt; 1 and a #gt; 0" in to_mermaid(graph.build_graph(d))


def test_long_values_and_many_params_are_shortened():
    g = graph.build_graph(load(QUAD))
    assert g.nodes["joystick"].params == ["source = script", "script = [7 items]"]
    d = load_text("blockrun: 1\nparams: {a: 1.0}\nblocks:\n"
                  "  q: {type: QuadcopterDynamics, m: 2 * a, g: 9.81, Ix: 0.1, Iy: 0.1, Iz: 0.2, k: 1.0e-4,\n"
                  "      b: 1.0e-6, lx: 0.2, ly: 0.2, kd: 0.0, inputs: [w]}\n"
                  "  w: {type: Constant, value: '1.0 + 2.0 + 3.0 + 4.0 + 5.0 + 6.0 + 7.0'}\n")
    g = graph.build_graph(d)
    assert g.nodes["q"].params == ["m = 2 * a", "g = 9.81", "Ix = 0.1", "Iy = 0.1", "(+6 more)"]
    assert g.nodes["w"].params == ["value = 1.0 + 2.0 + 3.0 + 4.0 + 5.0…"]   # the value in 28 characters


# -- what the picture leaves out, and how it is laid out (issue 16, item 19) ----------------------------

_SAME = re.compile(r"\b(\w+) = \1\b")


def test_a_param_passed_through_under_its_own_name_is_not_drawn():
    """`Ms: Ms` says nothing in a picture; `initial: omega0` or `gain: -w**2` does."""
    d = load(QUAD)
    for expand in (False, True):
        text, _, _ = dot_of(d, expand)
        assert not _SAME.findall(text), expand
        assert "initial = -omega0" in text
    g = graph.build_graph(d)
    assert g.nodes["motor1"].params == ["initial = omega0"]     # Ms, Omega_idle and tc pass through
    assert g.nodes["quad"].params == [] and "<I>QuadcopterDynamics</I>" in to_dot(g)
    # a subsystem shows the overrides it is given, but not those passed through
    sub = load_text("blockrun: 1\nparams: {k: 2.0}\nblocks:\n  c: {type: Constant, value: 1.0}\n"
                    "  s:\n    type: Subsystem\n    params: {k: k, j: 3 * k}\n    inputs: [c]\n"
                    "    diagram:\n      blockrun: 1\n      params: {k: 1.0, j: 1.0}\n      blocks:\n"
                    "        u: {type: Inport}\n        g: {type: Gain, gain: j, inputs: [u]}\n"
                    "        y: {type: Outport, inputs: [g]}\n")
    assert graph.build_graph(sub).nodes["s"].params == ["inline diagram", "j = 3 * k"]


QUAD_FEEDBACK = {("position_sensor", "position", "controller", "position"),
                 ("position_sensor", "velocity", "controller", "velocity"),
                 ("attitude_sensor", "angles", "controller", "angles"),
                 ("rate_sensor", "rates", "controller", "rates"),
                 ("rotor_speeds", "out", "controller", "omega")}


def forward_is_acyclic(edges, feedback):
    import networkx as nx
    return nx.is_directed_acyclic_graph(nx.DiGraph([(e[0], e[2]) for e in edges if e not in feedback]))


def test_feedback_wires_are_the_sensor_readings_and_are_drawn_apart():
    """The wires closing quad_fl's loop are the readings fed back into the controller: they take
    no part in the left-to-right order and turn at a point of their own before their input."""
    text = to_dot(graph.build_graph(load(QUAD)))
    edges, feedback = dot_edges(text)
    assert feedback == QUAD_FEEDBACK and forward_is_acyclic(edges, feedback)
    assert '"rate_sensor":"o_rates":s -> "controller:rates:feedback" [constraint=false, arrowhead=none,' in text
    assert '"controller:rates:feedback" -> "controller":"i_rates":w [' in text
    assert '"controller:rates:feedback" [shape=point' in text
    assert text.count("constraint=false") == len(QUAD_FEEDBACK)
    # mass_spring has no source: the walk starts at its first block, and both loops are cut
    edges, feedback = dot_edges(to_dot(graph.build_graph(load(MASS))))
    assert feedback == {("v", "out", "x", "in"), ("kv", "out", "acc", "in2")}
    assert forward_is_acyclic(edges, feedback)


def test_feedback_wires_are_dashed_in_dot_and_in_mermaid_alike():
    """Every wire closing a loop, and no other, is dashed in the feedback colour in both formats:
    DOT's two edges of it, and Mermaid's dotted link (-.->) styled by a linkStyle."""
    for path, expand in ((MASS, False), (QUAD, False), (QUAD, True)):
        g = graph.build_graph(load(path), expand)
        marked = {i for i, w in enumerate(g.wires) if w.feedback}
        assert marked, path
        dashed = [line for line in to_dot(g).splitlines() if " -> " in line and "style=dashed" in line]
        assert len(dashed) == 2 * len(marked)
        assert all(f'color="{graph.FEEDBACK_COLOUR}"' in line and 'class="feedback"' in line for line in dashed)
        text = to_mermaid(g)
        links = _MEDGE.findall(text)
        assert len(links) == len(g.wires)
        assert {i for i, (_, arrow, _, _) in enumerate(links) if arrow == "-.->"} == marked
        assert f"\n  linkStyle {','.join(str(i) for i in sorted(marked))} stroke:{graph.FEEDBACK_COLOUR}\n" in text
    text = to_mermaid(graph.build_graph(load(MASS)))
    assert '\n  n_v -.->|"out → in"| n_x\n' in text and '\n  n_kv -.->|"out → in2"| n_acc\n' in text
    chain = graph.build_graph(load_text("blockrun: 1\nblocks:\n  c: {type: Constant, value: 1.0}\n"
                                        "  g: {type: Gain, gain: 2.0, inputs: [c]}\n"))
    assert "dashed" not in to_dot(chain) and "-.->" not in to_mermaid(chain) and "linkStyle" not in to_mermaid(chain)


def test_feedback_is_found_level_by_level_when_expanded():
    """Expanded, the loop runs through the controller's insides; it is still cut where the
    diagram's author closed it: the sensor wires into the controller's Inports, nothing inside."""
    d = load(QUAD)
    text = to_dot(graph.build_graph(d, expand=True))
    edges, feedback = dot_edges(text)
    assert feedback == {(s, p, f"controller.{port}", "") for s, p, _, port in QUAD_FEEDBACK}
    assert forward_is_acyclic(edges, feedback)
    # the wire turns at the level it is written at: outside the controller's cluster
    assert '\n  "controller.rates:in:feedback" [shape=point' in text
    loop = load_text("blockrun: 1\nblocks:\n  c: {type: Constant, value: 1.0}\n"
                     "  e: {type: Sum, signs: '+-', inputs: [c, s.y]}\n"
                     "  s:\n    type: Subsystem\n    inputs: [e]\n    diagram:\n      blockrun: 1\n"
                     "      blocks:\n        u: {type: Inport}\n        x: {type: Integrator, inputs: [u]}\n"
                     "        y: {type: Outport, inputs: [x]}\n")
    for expand in (False, True):
        edges, feedback = dot_edges(to_dot(graph.build_graph(loop, expand)))
        assert feedback == {("s", "y", "e", "in2") if not expand else ("s.y", "", "e", "in2")}
        assert forward_is_acyclic(edges, feedback)


def test_an_expanded_diagram_flows_downwards_in_labelled_clusters():
    """quad_fl's longest signal path is 46 blocks long: drawn left to right that is a picture
    many pages wide, so expanded subsystems are drawn top to bottom, inputs above each block."""
    d = load(QUAD)
    text, _, _ = dot_of(d, expand=True)
    assert "rankdir=TB" in text and "rankdir=LR" not in text
    subsystems = {"controller": "quad_fl/controller.yaml", "controller.sticks": "sticks.yaml",
                  "controller.vertical": "vertical.yaml", "controller.horizontal": "horizontal.yaml",
                  "controller.attitude": "attitude.yaml", "controller.rotors": "rotors.yaml",
                  "controller.voltages": "voltages.yaml"}
    for path, file in subsystems.items():
        name = path.rsplit(".", 1)[-1]
        assert f'subgraph "cluster_{path}" {{\n' in text
        assert f'label="{name}: Subsystem ({file})";' in text
    assert '"controller.vertical.e_z":"o_out":s -> "controller.vertical.p_z":"i_in":n;' in text
    label = re.search(r'"controller.vertical.e_z" \[label=<(.*)>, shape=plain\];', text)[1]
    assert label.index('PORT="i_in1"') < label.index("<B>e_z</B>") < label.index('PORT="o_out"')
    collapsed, _, _ = dot_of(d)
    assert "rankdir=LR" in collapsed
    assert "rankdir=LR" in to_dot(graph.build_graph(d, expand=True), graph.ACROSS)


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_quad_fl_pictures_read_at_page_width(tmp_path):
    """At Graphviz's default 96 dpi, unscaled (text at its own size), both pictures of quad_fl
    are at most 2500 px wide (expanded: 7574 x 2281 px before it flowed downwards)."""
    for expand in ([], ["--expand"]):
        out = tmp_path / f"quad{len(expand)}.png"
        assert main(["graph", str(QUAD), "-o", str(out), "-q", *expand]) == 0
        if shutil.which("dot"):
            width, height = png_size(out.read_bytes())
            assert width <= 2500, (expand, width, height)
        else:
            assert not out.exists() and out.with_suffix(".dot").read_text().startswith("digraph")


def test_format_from_the_suffix():
    assert [picture.format_for(p, None) for p in ("a.svg", "a.PNG", "a.dot", "a.gv", "a.mmd", "a.md", "a")] == \
        ["svg", "png", "dot", "dot", "mermaid", "mermaid", "svg"]
    assert picture.format_for("a.svg", "dot") == "dot"


# -- the command line ---------------------------------------------------------------------------------


def test_cli_svg_with_dot_or_the_dot_text_without_it(tmp_path, capsys):
    out = tmp_path / "mass.svg"
    assert main(["graph", str(MASS), "-o", str(out)]) == 0
    stdout, err = capsys.readouterr()
    if shutil.which("dot"):
        svg = out.read_text()
        assert svg.lstrip().startswith("<?xml") and "<svg" in svg
        for name in ("x", "v", "kx", "kv", "acc"):
            assert f">{name}</text>" in svg
        assert err == ""
    else:
        assert not out.exists() and (tmp_path / "mass.dot").read_text().startswith("digraph")
        assert "'dot' program was not found" in err
    assert "mass_spring: wrote" in stdout and "(5 blocks, 6 wires)" in stdout


def test_cli_falls_back_to_dot_text_when_dot_is_missing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(picture, "run_dot", lambda dot, fmt: None)
    out = tmp_path / "pics" / "quad.png"
    assert main(["graph", str(QUAD), "-o", str(out)]) == 0
    stdout, err = capsys.readouterr()
    written = tmp_path / "pics" / "quad.dot"
    assert not out.exists() and written.read_text() == to_dot(graph.build_graph(load(QUAD)))
    assert err.startswith(f"note: Graphviz's 'dot' program was not found, so {written} has the DOT text")
    assert f"dot -Tpng {written} -o {out}" in err
    assert main(["graph", str(QUAD), "-o", str(out), "--quiet"]) == 0
    assert capsys.readouterr() == ("", "")


def test_cli_text_formats(tmp_path, capsys):
    assert main(["graph", str(MASS), "-o", "-", "--format", "mermaid"]) == 0
    assert capsys.readouterr().out == to_mermaid(graph.build_graph(load(MASS)))
    assert main(["graph", str(MASS), "-o", "-"]) == 0
    assert capsys.readouterr().out == to_dot(graph.build_graph(load(MASS)))
    assert main(["graph", str(QUAD), "-o", str(tmp_path / "q.mmd"), "--expand", "-q"]) == 0
    mermaid = (tmp_path / "q.mmd").read_text()
    assert mermaid.startswith("flowchart TB\n") and "subgraph c_controller__vertical" in mermaid


def test_cli_errors(tmp_path, capsys):
    assert main(["graph", str(MASS), "-o", "-", "--format", "svg"]) == 2
    assert "-o - writes text" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("blockrun: 1\nblocks:\n  g: {type: Gain, inputs: [h]}\n")
    assert main(["graph", str(bad), "-o", str(tmp_path / "b.dot")]) == 2
    assert capsys.readouterr().err.startswith(f"{bad}:3:28: error: g.in: unknown block 'h' in reference 'h'")
    assert not (tmp_path / "b.dot").exists()


def test_an_algebraic_loop_can_still_be_drawn():
    """Drawing needs a structurally valid diagram, not a compilable one: seeing the loop helps."""
    d = load_text("blockrun: 1\nblocks:\n  a: {type: Gain, inputs: [b]}\n  b: {type: Gain, inputs: [a]}\n")
    _, nodes, edges = dot_of(d)
    assert nodes == ["a", "b"] and set(edges) == {("b", "out", "a", "in"), ("a", "out", "b", "in")}
