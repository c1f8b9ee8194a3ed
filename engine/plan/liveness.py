"""Which blocks generated step code must compute: the liveness of a plan's nodes.

A node is *live* for a set of signals (the sinks) when one of them depends on its outputs
through direct-feedthrough inputs, at the current time; every other node's outputs are not
needed there, and the code generator (engine/plan/codegen.py) writes no code for it.
"""
from __future__ import annotations

from .plan import Node, Plan


def producers(plan: Plan) -> dict[int, Node]:
    """Signal id -> the node that computes it."""
    return {sid: nd for nd in plan.nodes for sid in nd.outs}


def live(plan: Plan, producer: dict[int, Node], sinks: set[int], continuous_only: bool = False) -> set[int]:
    """Indices of the nodes whose outputs `sinks` (signal ids) depend on at this time, through
    direct-feedthrough inputs (a host-driven block's inputs count always); with
    `continuous_only`, sampled and discrete-rate nodes (period != 0) are left out, as in a
    solver's minor stages."""
    found: set[int] = set()
    todo = list(sinks)
    while todo:
        nd = producer[todo.pop()]
        if nd.index in found or (continuous_only and nd.period != 0):
            continue
        found.add(nd.index)
        for port, sid in zip(nd.block.input_ports(), nd.ins):
            if port.feedthrough or nd.kind == "host":
                todo.append(sid)
    return found


def state_sinks(plan: Plan) -> set[int]:
    """The signals that continuous-state blocks read (their derivatives' inputs)."""
    return {sid for nd in plan.stateful for sid in nd.ins}


def update_sinks(plan: Plan) -> set[int]:
    """The signals that discrete-state blocks read (their updates' inputs)."""
    return {sid for nd in plan.discrete for sid in nd.ins}


def held_signals(plan: Plan) -> set[int]:
    """The outputs of sampled blocks (period > 1): computed at every hit, since later reads
    (observe, the steps between hits) take their held values."""
    return {sid for nd in plan.major if nd.period > 1 for sid in nd.outs}


def step_liveness(plan: Plan, producer: dict[int, Node]) -> tuple[set[int], set[int]]:
    """(nodes live in a step's pass at t_k, nodes live in the solver's minor stages): the
    recorded signals, held outputs and every state's inputs at t_k; the continuous states'
    inputs in the stages."""
    record = {sid for _, sid in plan.record}
    at_k = live(plan, producer, record | held_signals(plan) | state_sinks(plan) | update_sinks(plan))
    return at_k, live(plan, producer, state_sinks(plan), continuous_only=True)
