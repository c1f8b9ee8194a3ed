"""The automatic layout (engine/app/edit/autolayout.py) on quad_fl's levels: the barycentre
sweeps cut the crossings between neighbouring columns, and a wire spanning columns gets
waypoints that run between the blocks of the columns it crosses (the browser test checks the
drawn wires against the blocks)."""
from __future__ import annotations

import pytest

from blockrun.engine.app.edit import Workspace
from blockrun.engine.app.edit.autolayout import route_layout
from blockrun.engine.app.edit.model import level_model

LEVELS = [(), ("controller",), ("controller", "vertical"), ("controller", "attitude"), ("controller", "horizontal")]


@pytest.fixture(scope="module")
def models():
    from blockrun.engine import compile
    ws = Workspace("diagrams/quad_fl.yaml")
    plan = compile(ws.load())
    return {chain: level_model(ws, chain, plan) for chain in LEVELS}


def test_the_sweeps_cut_the_crossings_of_quad_fl_controller_to_less_than_half(models):
    counts = models[("controller",)]["auto_layout"]
    assert counts["crossings"] * 2 < counts["crossings_before"], counts
    for chain in LEVELS:   # never more than the order they start from (the diagram's)
        counts = models[chain]["auto_layout"]
        assert counts["crossings"] <= counts["crossings_before"], (chain, counts)


def _boxes(model):
    return {b["name"]: (b["x"], b["y"], b["x"] + b["w"], b["y"] + b["h"]) for b in model["blocks"]}


def test_a_wire_spanning_columns_runs_between_the_blocks_of_the_columns_it_crosses(models):
    for chain in LEVELS:
        m = models[chain]
        boxes = _boxes(m)
        lefts = sorted({b["x"] for b in m["blocks"]})
        long_wires = [w for w in m["wires"] if not w.get("feedback")
                      and lefts.index(boxes[w["to"]][0]) - lefts.index(boxes[w["from"]][0]) > 1]
        assert all("points" in w for w in long_wires), chain
        for w in long_wires:
            points = w["points"]
            assert len(points) == 2 * (lefts.index(boxes[w["to"]][0]) - lefts.index(boxes[w["from"]][0]) - 1)
            for (xa, ya), (xb, yb) in zip(points[::2], points[1::2]):   # straight through each column
                assert ya == yb and xa in lefts
                for name, (x0, y0, x1, y1) in boxes.items():
                    assert not (x0 < xb and xa < x1 and y0 < ya < y1), (chain, w["ref"], w["to"], name)


def test_a_source_that_is_not_an_inport_sits_just_before_what_it_feeds():
    heights = {n: 40 for n in ("u", "a", "b", "c", "k")}
    layout = route_layout(["u", "a", "b", "c", "k"], [("u", "a"), ("a", "b"), ("b", "c"), ("k", "c")], heights,
                          first=["u"])
    xs = {n: p[0] for n, p in layout.positions.items()}
    assert xs["u"] < xs["a"] < xs["b"] < xs["c"] and xs["k"] == xs["b"]
    assert layout.routes == {}


def test_the_wires_of_one_output_port_share_their_waypoints():
    heights = {n: 40 for n in "abcde"}
    wires = [("a", "b"), ("b", "c"), ("c", "d"), ("a", "d"), ("a", "e"), ("d", "e")]
    layout = route_layout(list("abcde"), wires, heights)
    assert layout.routes[4][:4] == layout.routes[3] and len(layout.routes[4]) == 6   # a -> d, a -> e: one lane
