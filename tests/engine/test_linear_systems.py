"""TransferFunction and StateSpace step responses through the engine, against scipy."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from blockrun.engine import Simulation, compile


@pytest.mark.parametrize("num, den", [
    ([1.0], [1.0, 2.0, 5.0]),                 # underdamped second order
    ([2.0, 1.0], [1.0, 3.0, 3.0, 1.0]),       # third order with a zero
    ([1.0, 0.5, 4.0], [2.0, 1.0, 4.0]),       # proper (direct feedthrough), den[0] != 1
])
def test_transfer_function_step_response_matches_scipy(diagram_text, num, den):
    d = diagram_text(f"""
    blockrun: 1
    simulation: {{t_end: 5.0, dt: 0.001, solver: rk4}}
    blocks:
      u:  {{type: Step, time: 0.0}}
      tf: {{type: TransferFunction, num: {num}, den: {den}, inputs: [u]}}
    record: {{y: tf}}
    """)
    rec = Simulation(compile(d)).run()
    _, y_ref = signal.step((num, den), T=rec.time)
    assert np.abs(rec["y"] - y_ref).max() < 1e-6


def test_state_space_step_response_matches_scipy(diagram_text):
    A = [[0.0, 1.0], [-4.0, -0.8]]
    B = [[0.0, 1.0], [1.0, 0.0]]
    C = [[1.0, 0.0], [0.5, 1.0]]
    D = [[0.0, 0.0], [0.2, 0.0]]
    d = diagram_text(f"""
    blockrun: 1
    simulation: {{t_end: 6.0, dt: 0.001, solver: rk4}}
    blocks:
      u:  {{type: Step, time: 0.0, after: [1.0, -0.5]}}
      ss: {{type: StateSpace, A: {A}, B: {B}, C: {C}, D: {D}, inputs: [u]}}
    record: {{y: ss}}
    """)
    rec = Simulation(compile(d)).run()
    sys = signal.StateSpace(A, B, C, D)
    _, y_ref, _ = signal.lsim(sys, U=np.tile([1.0, -0.5], (len(rec.time), 1)), T=rec.time)
    assert rec["y"].shape == (len(rec.time), 2)
    assert np.abs(rec["y"] - y_ref).max() < 1e-6


def test_first_order_lag_is_the_analytic_exponential(diagram_text):
    d = diagram_text("""
    blockrun: 1
    simulation: {t_end: 3.0, dt: 0.001}
    blocks:
      u: {type: Step, time: 0.0, after: 2.0}
      f: {type: FirstOrderLag, time_constant: 0.4, gain: 1.5, inputs: [u]}
    record: {y: f}
    """)
    rec = Simulation(compile(d)).run()
    assert np.abs(rec["y"] - 3.0 * (1 - np.exp(-rec.time / 0.4))).max() < 1e-9
