"""Fused code of the sources, continuous, discrete, quadcopter, sensor and joystick blocks.

Each case is a tiny diagram run by both backends (the interpreter `Simulation` and the
generated code of `FusedSimulation`), in scalar mode (N = 1: Python floats and the math
module) and in batch mode (N = 3, numpy cells, different numeric params per instance). The
emitters perform the numpy methods' IEEE operations in the same order, so the recordings are
compared bit for bit (`assert_array_equal`), except where a case says why not. Each case
also checks that the generated source calls no numpy method of the blocks it names
(`_b<index>.output(` and friends): they are emitted, not fallen back to.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine import Simulation, compile, load, load_text
from blockrun.engine.plan.codegen import generate
from blockrun.engine.backends.fused import FusedSimulation

FAST = {"t_end": 0.5, "dt": 0.01, "solver": "rk4"}
ROOT = Path(__file__).resolve().parents[2]
HOVER = math.sqrt(5.0 * 9.8 / (4 * 1.9851e-4))  # rotor speed whose thrust carries m g [rad/s]
SINE3 = {"type": "Sine", "amplitude": [1.0, -2.0, 0.5], "frequency": 1.3, "phase": 0.2, "bias": [0.1, 0.0, -0.3]}


@dataclass
class Case:
    id: str
    blocks: dict
    record: dict
    batch: list                       # three per-instance override dicts
    emitted: tuple                    # blocks whose nodes must not fall back to their numpy methods
    sim: dict = field(default_factory=lambda: dict(FAST))
    why_close: str = ""               # why the fused result may differ in the last bits ("" = exact)
    emitted_batch: tuple | None = None  # in batch mode, when it differs from `emitted`

    def text(self) -> str:
        # JSON is YAML (flow style)
        return json.dumps({"blockrun": 1, "name": self.id, "simulation": self.sim,
                           "blocks": self.blocks, "record": self.record})


def _sweep(name: str, *values) -> list:
    return [{name: v} for v in values]


EINSUM = "einsum may add three or more products in another order than the emitted left-to-right sum"

CASES = [
    # -- sources ----------------------------------------------------------------------------------
    Case("constant_scalar",
         {"c": {"type": "Constant", "value": 2.5}, "i": {"type": "Integrator", "inputs": ["c"]}},
         {"c": "c", "i": "i"}, _sweep("c.value", 1.0, 2.0, -3.0), ("c",)),
    # the noisy sensor falls back to numpy: it must get (N,) arrays from the Constant's cells,
    # also for the elements that are the same in every instance (literals in the code)
    Case("constant_vector",
         {"c": {"type": "Constant", "value": [1.0, -2.0, 3.0]},
          "s": {"type": "AttitudeSensor", "noise_std": 0.01, "inputs": ["c"]}},
         {"c": "c", "s": "s"}, _sweep("c.value", [1.0, 2.0, 3.0], [1.0, 5.0, 3.0], [1.0, -2.0, 3.0]), ("c",)),
    Case("step_scalar",
         {"st": {"type": "Step", "time": 0.25, "before": 1.0, "after": -2.0},
          "i": {"type": "Integrator", "inputs": ["st"]}},
         {"st": "st", "i": "i"}, _sweep("st.time", 0.25, 0.3, 0.35), ("st",)),
    Case("step_vector",
         {"st": {"type": "Step", "time": 0.3, "before": [0.0, 1.0], "after": [2.0, 3.0]},
          "i": {"type": "Integrator", "inputs": ["st"]}},
         {"st": "st", "i": "i"}, _sweep("st.after", [2.0, 3.0], [2.0, 4.0], [2.0, 5.0]), ("st",)),
    Case("ramp_scalar",
         {"r": {"type": "Ramp", "slope": 2.0, "start": 0.1, "initial": 1.0},
          "i": {"type": "Integrator", "inputs": ["r"]}},
         {"r": "r", "i": "i"}, _sweep("r.start", 0.1, 0.2, 0.05), ("r",)),
    Case("ramp_vector",
         {"r": {"type": "Ramp", "slope": [1.0, -1.0], "start": 0.2, "initial": [0.0, 0.5]},
          "i": {"type": "Integrator", "inputs": ["r"]}},
         {"r": "r", "i": "i"}, _sweep("r.slope", [1.0, -1.0], [2.0, -1.0], [3.0, 0.5]), ("r",)),
    Case("sine_scalar",
         {"s": {"type": "Sine", "amplitude": 2.0, "frequency": 1.5, "phase": 0.3, "bias": 0.5},
          "i": {"type": "Integrator", "inputs": ["s"]}},
         {"s": "s", "i": "i"}, _sweep("s.frequency", 1.5, 2.5, 0.7), ("s",)),
    Case("sine_vector",
         {"s": SINE3, "i": {"type": "Integrator", "inputs": ["s"]}},
         {"s": "s", "i": "i"}, _sweep("s.bias", [0.1, 0.0, -0.3], [0.2, 0.0, -0.3], [0.3, 0.0, 1.0]), ("s",)),
    Case("clock",
         {"c": {"type": "Clock"}, "i": {"type": "Integrator", "initial": 1.0, "inputs": ["c"]}},
         {"c": "c", "i": "i"}, _sweep("i.initial", 1.0, 2.0, 3.0), ("c",)),
    Case("timeline_linear_scalar",
         {"tl": {"type": "Timeline", "times": [0.1, 0.2, 0.35], "values": [1.0, 3.0, -1.0]},
          "i": {"type": "Integrator", "inputs": ["tl"]}},
         {"tl": "tl", "i": "i"}, _sweep("tl.values", [1.0, 3.0, -1.0], [1.0, 2.0, -1.0], [0.0, 3.0, 4.0]), ("tl",)),
    Case("timeline_linear_vector",
         {"tl": {"type": "Timeline", "times": [0.05, 0.2, 0.3, 0.4],
                 "values": [[0.0, 1.0], [1.0, 1.0], [2.0, -1.0], [0.5, 0.5]]},
          "i": {"type": "Integrator", "inputs": ["tl"]}},
         {"tl": "tl", "i": "i"},
         _sweep("tl.values", [[0.0, 1.0], [1.0, 1.0], [2.0, -1.0], [0.5, 0.5]],
                [[0.0, 1.0], [1.0, 2.0], [2.0, -1.0], [0.5, 0.5]], [[0.0, 1.0], [1.0, 3.0], [2.0, -1.0], [0.5, 0.7]]),
         ("tl",)),
    Case("timeline_hold_scalar",
         {"tl": {"type": "Timeline", "times": [0.1, 0.2, 0.3], "values": [1.0, 3.0, -1.0], "interpolation": "hold"},
          "i": {"type": "Integrator", "inputs": ["tl"]}},
         {"tl": "tl", "i": "i"}, _sweep("tl.values", [1.0, 3.0, -1.0], [1.0, 2.0, -1.0], [0.0, 3.0, 4.0]), ("tl",)),
    Case("timeline_hold_vector",
         {"tl": {"type": "Timeline", "times": [0.0, 0.15, 0.3], "interpolation": "hold",
                 "values": [[0.0, 1.0], [1.0, 1.0], [2.0, -1.0]]},
          "i": {"type": "Integrator", "inputs": ["tl"]}},
         {"tl": "tl", "i": "i"},
         _sweep("tl.values", [[0.0, 1.0], [1.0, 1.0], [2.0, -1.0]], [[0.0, 1.0], [1.0, 2.0], [2.0, -1.0]],
                [[0.0, 1.0], [1.0, 1.0], [2.0, -7.0]]), ("tl",)),
    # breakpoints that vary per instance: the batch code calls the numpy method (by design)
    Case("timeline_times_per_instance",
         {"tl": {"type": "Timeline", "times": [0.1, 0.2, 0.35], "values": [1.0, 3.0, -1.0]},
          "i": {"type": "Integrator", "inputs": ["tl"]}},
         {"tl": "tl", "i": "i"}, _sweep("tl.times", [0.1, 0.2, 0.35], [0.1, 0.25, 0.35], [0.0, 0.2, 0.4]),
         ("tl",), emitted_batch=()),
    # -- continuous -------------------------------------------------------------------------------
    Case("integrator_scalar",
         {"s": {"type": "Sine", "frequency": 2.0}, "i": {"type": "Integrator", "initial": 0.5, "inputs": ["s"]}},
         {"i": "i"}, _sweep("i.initial", 0.5, -1.0, 2.0), ("s", "i")),
    Case("integrator_vector",
         {"s": SINE3, "i": {"type": "Integrator", "initial": [0.0, 1.0, 2.0], "inputs": ["s"]}},
         {"i": "i"}, _sweep("i.initial", [0.0, 1.0, 2.0], [1.0, 1.0, 2.0], [0.0, -1.0, 3.0]), ("s", "i")),
    Case("integrator_limits",
         {"s": {"type": "Sine", "amplitude": 5.0, "frequency": 1.0},
          "i": {"type": "Integrator", "lower": -0.3, "upper": 0.4, "inputs": ["s"]},
          "v": {"type": "Integrator", "lower": -0.2, "upper": 0.2, "initial": [0.0, 0.1, -0.1],
                "inputs": ["s3"]},
          "s3": {**SINE3, "amplitude": [3.0, -4.0, 2.0]}},
         {"i": "i", "v": "v"}, _sweep("i.initial", 0.0, 0.3, -0.2), ("s", "i", "v", "s3"),
         sim={"t_end": 2.0, "dt": 0.01, "solver": "rk4"}),
    Case("derivative_scalar",
         {"s": {"type": "Sine", "frequency": 2.0}, "d": {"type": "Derivative", "inputs": ["s"]}},
         {"d": "d"}, _sweep("s.frequency", 2.0, 1.0, 3.0), ("s", "d")),
    Case("derivative_vector",
         {"s": SINE3, "d": {"type": "Derivative", "inputs": ["s"]}},
         {"d": "d"}, _sweep("s.frequency", 1.3, 1.0, 3.0), ("s", "d")),
    # held over the stages: its value comes from the pass at t_k, never from a stage
    Case("derivative_kick_scalar",
         {"st": {"type": "Step", "time": 0.25, "after": 2.0}, "d": {"type": "Derivative", "inputs": ["st"]},
          "i": {"type": "Integrator", "inputs": ["d"]}},
         {"d": "d", "i": "i"}, _sweep("st.after", 2.0, -1.0, 0.5), ("st", "d", "i")),
    Case("derivative_kick_vector",
         {"st": {"type": "Step", "time": 0.25, "before": [1.0, 0.0], "after": [2.0, -3.0]},
          "s": {"type": "Sine", "amplitude": [1.0, 0.5], "frequency": 2.0},
          "u": {"type": "Sum", "signs": "++", "inputs": ["st", "s"]},
          "d": {"type": "Derivative", "inputs": ["u"]}, "i": {"type": "Integrator", "inputs": ["d"]}},
         {"d": "d", "i": "i"}, _sweep("st.after", [2.0, -3.0], [2.0, 1.0], [0.0, 4.0]), ("st", "s", "u", "d", "i")),
    Case("derivative_pid_loop",
         {"r": {"type": "Step", "time": 0.1, "after": 1.0},
          "e": {"type": "Sum", "signs": "+-", "inputs": ["r", "y"]},
          "kp": {"type": "Gain", "gain": 2.0, "inputs": ["e"]},
          "ie": {"type": "Integrator", "inputs": ["e"]},
          "de": {"type": "Derivative", "inputs": ["e"]},
          "kd": {"type": "Gain", "gain": 0.5, "inputs": ["de"]},
          "u": {"type": "Sum", "signs": "+++", "inputs": ["kp", "ie", "kd"]},
          "y": {"type": "TransferFunction", "num": [1.0], "den": [1.0, 2.0, 2.0], "inputs": ["u"]}},
         {"de": "de", "u": "u", "y": "y"}, _sweep("kd.gain", 0.5, 0.2, 1.0), ("r", "e", "kp", "ie", "de", "kd", "u", "y")),
    Case("lag_scalar",
         {"u": {"type": "Step", "time": 0.0, "after": 2.0},
          "f": {"type": "FirstOrderLag", "time_constant": 0.1, "gain": 1.5, "inputs": ["u"]}},
         {"f": "f"}, _sweep("f.time_constant", 0.1, 0.2, 0.05), ("u", "f")),
    Case("lag_vector",
         {"u": {"type": "Sine", "frequency": 1.0},
          "f": {"type": "FirstOrderLag", "time_constant": 0.1, "gain": [1.0, 2.0, 3.0], "initial": [0.0, 1.0, 0.0],
                "inputs": ["u"]}},
         {"f": "f"}, _sweep("f.gain", [1.0, 2.0, 3.0], [1.0, 2.5, 3.0], [-1.0, 0.0, 3.0]), ("u", "f")),
    Case("tf_second_order",
         {"u": {"type": "Step", "time": 0.0},
          "tf": {"type": "TransferFunction", "num": [1.0], "den": [1.0, 2.0, 5.0], "inputs": ["u"]}},
         {"tf": "tf"}, _sweep("tf.den", [1.0, 2.0, 5.0], [1.0, 3.0, 5.0], [2.0, 1.0, 4.0]), ("u", "tf")),
    Case("tf_feedthrough",
         {"u": {"type": "Sine", "frequency": 2.0},
          "tf": {"type": "TransferFunction", "num": [1.0, 0.5, 4.0], "den": [2.0, 1.0, 4.0], "inputs": ["u"]}},
         {"tf": "tf"}, _sweep("tf.num", [1.0, 0.5, 4.0], [2.0, 0.5, 4.0], [1.0, 1.0, 3.0]), ("u", "tf")),
    Case("tf_third_order",
         {"u": {"type": "Step", "time": 0.0},
          "tf": {"type": "TransferFunction", "num": [2.0, 1.0], "den": [1.0, 3.0, 3.0, 1.0], "inputs": ["u"]}},
         {"tf": "tf"}, _sweep("tf.den", [1.0, 3.0, 3.0, 1.0], [1.0, 3.0, 4.0, 1.0], [1.0, 2.0, 3.0, 1.5]),
         ("u", "tf"), why_close=EINSUM),
    Case("ss_vector_feedthrough",
         {"u": {"type": "Sine", "amplitude": [1.0, -0.5], "frequency": 1.0},
          "ss": {"type": "StateSpace", "A": [[0.0, 1.0], [-4.0, -0.8]], "B": [[0.0, 1.0], [1.0, 0.0]],
                 "C": [[1.0, 0.0], [0.5, 1.0]], "D": [[0.0, 0.0], [0.2, 0.0]], "inputs": ["u"]}},
         {"ss": "ss"},
         _sweep("ss.A", [[0.0, 1.0], [-4.0, -0.8]], [[0.0, 1.0], [-3.0, -0.8]], [[0.1, 1.0], [-4.0, -1.5]]),
         ("u", "ss")),
    Case("ss_three_states",
         {"u": {"type": "Sine", "amplitude": [1.0, -0.5], "frequency": 1.0},
          "ss": {"type": "StateSpace", "A": [[-1.0, 0.5, 0.1], [0.0, -2.0, 1.0], [0.3, -0.2, -0.5]],
                 "B": [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]], "C": [[1.0, 2.0, 3.0]], "initial": [1.0, 0.0, -1.0],
                 "inputs": ["u"]}},
         {"ss": "ss"},
         _sweep("ss.C", [[1.0, 2.0, 3.0]], [[1.0, 0.0, 3.0]], [[-1.0, 2.0, 0.5]]), ("u", "ss"), why_close=EINSUM),
    # -- discrete (sampled at 3 dt) ---------------------------------------------------------------
    Case("unit_delay",
         {"s": SINE3, "d": {"type": "UnitDelay", "sample_time": 0.03, "initial": [0.5, 0.0, 1.0], "inputs": ["s"]},
          "s1": {"type": "Sine", "frequency": 3.0}, "d1": {"type": "UnitDelay", "initial": 0.25, "inputs": ["s1"]},
          "i": {"type": "Integrator", "inputs": ["d"]}},
         {"d": "d", "d1": "d1", "i": "i"}, _sweep("d1.initial", 0.25, 0.5, -1.0), ("s", "d", "s1", "d1", "i")),
    Case("zero_order_hold",
         {"s": {"type": "Sine", "frequency": 2.0}, "z": {"type": "ZeroOrderHold", "sample_time": 0.03, "inputs": ["s"]},
          "s3": SINE3, "z3": {"type": "ZeroOrderHold", "sample_time": 0.03, "inputs": ["s3"]},
          "i": {"type": "Integrator", "inputs": ["z"]}},
         {"z": "z", "z3": "z3", "i": "i"}, _sweep("s.frequency", 2.0, 1.0, 4.0), ("s", "z", "s3", "z3", "i")),
    Case("discrete_integrator",
         {"s": {"type": "Sine", "frequency": 2.0},
          "di": {"type": "DiscreteIntegrator", "sample_time": 0.03, "gain": [1.0, 2.0], "initial": [0.0, 1.0],
                 "inputs": ["s"]},
          "dj": {"type": "DiscreteIntegrator", "gain": 0.5, "inputs": ["s"]}},
         {"di": "di", "dj": "dj"}, _sweep("di.gain", [1.0, 2.0], [1.0, 3.0], [-1.0, 0.5]), ("s", "di", "dj")),
    Case("track_hold",
         {"s": SINE3, "c": {"type": "Sine", "frequency": 3.0},
          "on": {"type": "Compare", "op": ">", "constant": 0.0, "inputs": ["c"]},
          "th": {"type": "TrackHold", "initial": [1.0, 2.0, 3.0], "inputs": ["s", "on"]},
          "s1": {"type": "Sine", "frequency": 1.0},
          "th1": {"type": "TrackHold", "initial": -1.0, "inputs": ["s1", "on"]}},
         {"th": "th", "th1": "th1"}, _sweep("c.frequency", 3.0, 2.0, 5.0), ("s", "c", "th", "s1", "th1"),
         sim={"t_end": 1.0, "dt": 0.01, "solver": "rk4"}),
    # -- quadcopter -------------------------------------------------------------------------------
    Case("quad_hover",
         {"w": {"type": "Constant", "value": [HOVER, -HOVER, HOVER, -HOVER]},
          "quad": {"type": "QuadcopterDynamics", "inputs": ["w"]},
          "forces": {"type": "RotorForces", "inputs": ["w"]}},
         {"p": "quad.position", "v": "quad.velocity", "a": "quad.angles", "r": "quad.rates",
          "T": "forces.thrust", "tau": "forces.torques"},
         _sweep("quad.m", 5.0, 5.2, 4.9), ("w", "quad", "forces")),
    Case("quad_tilted",
         {"w": {"type": "Constant", "value": [HOVER * 1.02, -HOVER * 0.99, HOVER * 0.98, -HOVER * 1.01]},
          "quad": {"type": "QuadcopterDynamics", "angles0": [0.1, -0.2, 0.3], "velocity0": [1.0, -0.5, 0.2],
                   "rates0": [0.1, 0.2, -0.1], "position0": [0.0, 0.0, 1.0], "inputs": ["w"]},
          "forces": {"type": "RotorForces", "inputs": ["w"]}},
         {"p": "quad.position", "v": "quad.velocity", "a": "quad.angles", "r": "quad.rates",
          "T": "forces.thrust", "tau": "forces.torques"},
         [{"quad.kd": 0.1536, "w.value": [HOVER * 1.02, -HOVER * 0.99, HOVER * 0.98, -HOVER * 1.01]},
          {"quad.kd": 0.3, "quad.Ix": 0.09, "w.value": [HOVER, -HOVER * 1.03, HOVER, -HOVER]},
          {"quad.kd": 0.0, "quad.m": 4.0, "forces.b": 1e-5}],
         ("w", "quad", "forces"), sim={"t_end": 1.0, "dt": 0.001, "solver": "rk4"}),
    Case("motors",
         {"v": {"type": "Sine", "amplitude": 0.3, "frequency": 2.0, "bias": 0.9},
          "m1": {"type": "ElectricMotor", "initial": 100.0, "inputs": ["v"]},
          "m1c": {"type": "ElectricMotor", "u_max": 1.0, "initial": 100.0, "inputs": ["v"]},
          "v4": {"type": "Sine", "amplitude": [0.3, -0.3, 0.5, -0.5], "frequency": 2.0, "bias": [0.9, -0.9, 0.9, -0.9]},
          "m4": {"type": "ElectricMotor", "u_max": 1.1, "initial": [300.0, -300.0, 300.0, -300.0], "inputs": ["v4"]},
          "m4s": {"type": "ElectricMotor", "u_max": 1.0, "initial": [0.0, 1.0, 2.0, 3.0], "inputs": ["v"]}},
         {"m1": "m1", "m1c": "m1c", "m4": "m4", "m4s": "m4s"},
         [{"m1.tc": 0.1, "m4.u_max": 1.1}, {"m1.tc": 0.2, "m4.u_max": 1.0}, {"m1.tc": 0.05, "m4.tc": 0.2}],
         ("v", "m1", "m1c", "v4", "m4", "m4s")),
    # -- sensors ----------------------------------------------------------------------------------
    Case("sensors_ideal",
         {"p": SINE3, "v": {**SINE3, "frequency": 0.7}, "a": {**SINE3, "phase": 1.0},
          "ps": {"type": "PositionSensor", "inputs": ["p", "v"]},
          "as": {"type": "AttitudeSensor", "inputs": ["a"]}, "rs": {"type": "AngularRateSensor", "inputs": ["v"]}},
         {"pp": "ps.position", "pv": "ps.velocity", "a": "as", "r": "rs"},
         _sweep("p.frequency", 1.3, 2.0, 0.5), ("p", "v", "a", "ps", "as", "rs")),
    Case("sensors_bias",
         {"p": SINE3, "v": {**SINE3, "frequency": 0.7},
          "ps": {"type": "PositionSensor", "bias": [0.1, -0.2, 0.3], "velocity_bias": 0.05, "inputs": ["p", "v"]},
          "as": {"type": "AttitudeSensor", "bias": 0.01, "inputs": ["p"]},
          "rs": {"type": "AngularRateSensor", "bias": [0.0, 0.0, 0.2], "inputs": ["v"]}},
         {"pp": "ps.position", "pv": "ps.velocity", "a": "as", "r": "rs"},
         [{"ps.bias": [0.1, -0.2, 0.3]}, {"ps.bias": [0.1, 0.2, 0.3], "as.bias": 0.02}, {"rs.bias": [1.0, 0.0, 0.2]}],
         ("p", "v", "ps", "as", "rs")),
    # noise: the numpy methods (allowed fallback); still the same numbers
    Case("sensors_noisy",
         {"p": SINE3, "v": {**SINE3, "frequency": 0.7},
          "ps": {"type": "PositionSensor", "noise_std": 0.1, "velocity_noise_std": [0.0, 0.1, 0.2], "seed": 3,
                 "inputs": ["p", "v"]},
          "as": {"type": "AttitudeSensor", "noise_std": 0.05, "bias": 0.1, "seed": 4, "inputs": ["p"]},
          "rs": {"type": "AngularRateSensor", "noise_std": 0.02, "sample_time": 0.03, "inputs": ["v"]},
          "i": {"type": "Integrator", "inputs": ["as"]}},
         {"pp": "ps.position", "pv": "ps.velocity", "a": "as", "r": "rs", "i": "i"},
         [{"ps.seed": 1, "as.seed": 1}, {"ps.seed": 2, "as.seed": 7}, {"ps.seed": 3, "rs.seed": 9}], ("p", "v", "i")),
    Case("sensors_sampled",
         {"p": SINE3, "v": {**SINE3, "frequency": 0.7},
          "ps": {"type": "PositionSensor", "sample_time": 0.03, "bias": 0.1, "inputs": ["p", "v"]},
          "as": {"type": "AttitudeSensor", "sample_time": 0.03, "inputs": ["p"]},
          "rs": {"type": "AngularRateSensor", "sample_time": -1, "bias": [0.1, 0.2, 0.3], "inputs": ["v"]},
          "i": {"type": "Integrator", "inputs": ["as"]}},
         {"pp": "ps.position", "pv": "ps.velocity", "a": "as", "r": "rs", "i": "i"},
         _sweep("ps.bias", [0.1, 0.1, 0.1], [0.2, 0.1, 0.1], [0.1, 0.0, -0.1]), ("p", "v", "ps", "as", "rs", "i")),
    Case("sensors_differentiate",
         {"p": SINE3, "v": {**SINE3, "frequency": 0.7},
          "ps": {"type": "PositionSensor", "velocity_mode": "differentiate", "bias": [0.1, 0.0, 0.0],
                 "inputs": ["p", "v"]},
          "pt": {"type": "PositionSensor", "velocity_mode": "differentiate", "sample_time": 0.03,
                 "inputs": ["p", "v"]}},
         {"pp": "ps.position", "pv": "ps.velocity", "tp": "pt.position", "tv": "pt.velocity"},
         _sweep("ps.bias", [0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.0, 0.5]), ("p", "v", "ps", "pt")),
    # -- joystick ---------------------------------------------------------------------------------
    Case("joystick_script",
         {"js": {"type": "Joystick", "deadband": 0.1,
                 "script": [[0.05, 0.0, 0.5, 0.0, 0.0], [0.2, -1.0, 0.05, 0.3, 0.0], [0.31, 0.0, 0.0, 0.0, 1.0]]},
          "i": {"type": "Integrator", "inputs": ["js.left_y"]}},
         {"lx": "js.left_x", "ly": "js.left_y", "rx": "js.right_x", "ry": "js.right_y", "i": "i"},
         _sweep("js.deadband", 0.1, 0.0, 0.2), ("js", "i")),
]


def _plan(case: Case, batch: bool):
    d = load_text(case.text(), f"<{case.id}>")
    return compile(d, batch=case.batch) if batch else compile(d)


def _compare(case: Case, plan) -> None:
    a = Simulation(plan).run()
    b = FusedSimulation(plan).run()
    np.testing.assert_array_equal(b.time, a.time)
    assert len(a) == plan.n_steps + 1
    for name in a.names:
        want, got = a.column(name), b.column(name)
        assert got.shape == want.shape
        if case.why_close:
            # see the case's why_close; atol for the elements that pass through zero
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15, err_msg=f"{case.id}: {name}")
        else:
            np.testing.assert_array_equal(got, want, err_msg=f"{case.id}: {name}")


def _assert_emitted(plan, names: tuple) -> None:
    source = generate(plan).source
    nodes = {nd.path: nd for nd in plan.nodes}
    for name in names:
        nd = nodes[name]
        for method in ("output", "derivative", "update"):
            assert f"_b{nd.index}.{method}(" not in source, f"{name} ({nd.type}) falls back to {method}"


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_scalar_mode_matches_the_interpreter(case):
    plan = _plan(case, batch=False)
    assert plan.n == 1 and not generate(plan).batch
    _assert_emitted(plan, case.emitted)
    _compare(case, plan)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_batch_mode_matches_the_interpreter(case):
    plan = _plan(case, batch=True)
    assert plan.n == 3 and generate(plan).batch
    _assert_emitted(plan, case.emitted if case.emitted_batch is None else case.emitted_batch)
    _compare(case, plan)
    # the instances really differ, so the batch code is not a copy of one instance
    a = Simulation(plan).run()
    assert any(not np.array_equal(a.column(n)[:, 0], a.column(n)[:, 1]) or
               not np.array_equal(a.column(n)[:, 1], a.column(n)[:, 2]) for n in a.names)


def test_noisy_sensors_are_traced_and_draw_the_interpreters_noise():
    # their noise is ops.gaussian (engine/model/noise.py): straight-line code, no numpy call
    case = next(c for c in CASES if c.id == "sensors_noisy")
    plan = _plan(case, batch=False)
    source = generate(plan).source
    sensors = [nd for nd in plan.nodes if nd.path in ("ps", "as", "rs")]
    assert len(sensors) == 3
    for nd in sensors:
        assert f"_b{nd.index}." not in source
    _compare(case, plan)


def test_timeline_search_covers_every_interval():
    # many breakpoints, t on and between them: the written-out binary search against numpy's
    times = [0.0, 0.01, 0.05, 0.1, 0.11, 0.2, 0.25, 0.3, 0.33, 0.4, 0.45]
    values = [float(i * i) - 3.0 for i in range(len(times))]
    for interp in ("linear", "hold"):
        case = Case(f"tl_{interp}", {"tl": {"type": "Timeline", "times": times, "values": values,
                                           "interpolation": interp}},
                    {"tl": "tl"}, [], ("tl",), sim={"t_end": 0.5, "dt": 0.005, "solver": "rk4"})
        plan = _plan(case, batch=False)
        _assert_emitted(plan, ("tl",))
        _compare(case, plan)
        seen = len(set(Simulation(plan).run()["tl"].tolist()))
        assert seen > len(times) if interp == "linear" else seen == len(times)  # every row reached


def test_quad_fl_fused_agrees_with_the_interpreter():
    plan = compile(load(ROOT / "diagrams" / "quad_fl.yaml"), t_end=2.0)
    a = Simulation(plan).run()
    b = FusedSimulation(plan).run()
    assert len(a) == len(b) == 2001
    for name in a.names:
        np.testing.assert_allclose(b.column(name), a.column(name), rtol=1e-9, atol=1e-9, err_msg=name)
