"""Fused code of the arithmetic, trigonometric, logic, routing and Expression blocks.

Every block runs in a tiny diagram under both backends, in scalar mode (N = 1, math module)
and in batch mode (N = 3, numpy, different params per instance): the traces must be equal
bitwise, except where scalar mode's math functions and numpy's may differ by an ulp (tan,
asin, acos, atan, atan2, exp, log, ..., pow: numpy uses its own SIMD implementations). The
generated code must not fall back to the block's numpy method, and domain faults must be
reported by the fused backend as by the interpreter (same block, port and time).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from blockrun.engine import Simulation, SimulationFault, compile, load_text
from blockrun.engine.backends.fused import FusedSimulation

SOURCES = {
    "a": {"type": "Sine", "amplitude": 1.5, "frequency": 3.0, "phase": 0.3, "bias": 0.2},
    "b": {"type": "Ramp", "slope": -2.0, "initial": 1.1},
    "c": {"type": "Clock"},
    "v": {"type": "Sine", "amplitude": [1.0, -2.0, 0.5], "frequency": 2.0, "bias": [0.3, 0.1, -0.4]},
    "w": {"type": "Ramp", "slope": [1.0, 2.0, -3.0], "initial": [0.5, -1.0, 2.0]},
    "pos": {"type": "Sine", "amplitude": 0.5, "frequency": 2.0, "bias": 2.0},
    "posv": {"type": "Ramp", "slope": [1.0, 3.0, 0.5], "initial": [0.7, 1.3, 4.0]},
    "unit": {"type": "Sine", "amplitude": 0.9, "frequency": 4.0, "phase": 0.1},
    "unitv": {"type": "Sine", "amplitude": [0.9, -0.6, 0.99], "frequency": 3.0},
    "z": {"type": "Constant", "value": [0.0, -1.0, 2.0]},
    "zs": {"type": "Constant", "value": 0.0},
    "big": {"type": "Ramp", "slope": 1.0, "initial": 0.3},   # 0.3 .. 0.35: crosses the constant 0.32
    "four": {"type": "Constant", "value": [1.0, 2.0, 3.0, 4.0]},
    # 16 positive elements: enough values to catch an ulp of difference in pow's variants
    "poslong": {"type": "Sine", "amplitude": [0.1 * i for i in range(1, 17)],
                "bias": [1.7 + 0.37 * i for i in range(16)], "frequency": 7.0},
}

#: per-instance source values for batch mode (N = 3)
SOURCE_BATCH = [
    {"a.amplitude": 1.5, "b.slope": -2.0, "v.frequency": 2.0, "pos.bias": 2.0, "unit.amplitude": 0.9},
    {"a.amplitude": 0.7, "b.slope": 1.0, "v.frequency": 5.0, "pos.bias": 3.0, "unit.amplitude": -0.5},
    {"a.amplitude": -2.5, "b.slope": 0.5, "v.frequency": 1.0, "pos.bias": 1.2, "unit.amplitude": 0.3},
]

ULP = ("ulp",)      # scalar mode may differ by an ulp (math vs numpy), batch mode exact
EXACT = ("exact",)


def _doc(block: dict, outputs: list[str], extra: dict | None = None, record: dict | None = None) -> str:
    blocks = dict(SOURCES)
    blocks.update(extra or {})
    blocks["blk"] = block
    doc = {"blockrun": 1, "name": "lib_a", "params": {"k": 1.5, "m": -0.25},
           "simulation": {"t_end": 0.05, "dt": 0.01, "solver": "rk4"},
           "blocks": blocks, "record": {**{o: f"blk.{o}" for o in outputs}, **(record or {})}}
    return json.dumps(doc)  # JSON is YAML


def _run_both(text: str, batch=None):
    plan = compile(load_text(text, "<test>"), batch=batch)
    ref, fused = Simulation(plan).run(), FusedSimulation(plan)
    return plan, ref, fused, fused.run()


def _no_fallback(plan, fused: FusedSimulation, path: str = "blk") -> None:
    (index,) = [nd.index for nd in plan.nodes if nd.path == path]
    assert f"_b{index}.output(" not in fused.code.source, fused.code.source


def _compare(ref, out, exact: bool) -> None:
    assert np.array_equal(ref.time, out.time)
    for name in ref.names:
        a, b = ref.column(name).astype(float), out.column(name).astype(float)
        assert a.shape == b.shape
        assert np.isfinite(a).all()
        if exact:
            np.testing.assert_array_equal(b, a, err_msg=name)
        else:
            np.testing.assert_allclose(b, a, rtol=1e-15, atol=0, err_msg=name)
        if exact:  # signed zeros too
            assert np.array_equal(np.signbit(a), np.signbit(b)), name


def _check(block: dict, outputs=("out",), tol=EXACT, batch_params=None, extra=None, path="blk", record=None):
    """Run `block` (inputs from SOURCES) both ways, scalar and batch; compare every output."""
    text = _doc(block, list(outputs), extra, record)
    plan, ref, fused, out = _run_both(text)
    assert not fused.code.batch
    _no_fallback(plan, fused, path)
    _compare(ref, out, exact=tol is EXACT)
    batch = [dict(s) for s in SOURCE_BATCH]
    for name, values in (batch_params or {}).items():
        for inst, v in zip(batch, values):
            inst[name] = v
    plan, ref, fused, out = _run_both(text, batch)
    assert fused.code.batch and plan.n == 3
    _no_fallback(plan, fused, path)
    _compare(ref, out, exact=True)  # numpy on both sides
    return fused


def _b(type_: str, inputs, **params) -> dict:
    return {"type": type_, "inputs": inputs, **params}


# -- arithmetic ------------------------------------------------------------------------------------


@pytest.mark.parametrize("ops, inputs", [
    ("**", ["a", "b"]), ("*/", ["v", "a"]), ("/*", ["b", "w"]), ("*/*", ["w", "pos", "v"]),
    ("//", ["pos", "posv"]), ("*", ["v"]), ("/", ["posv"]), ("*", ["a"]), ("/", ["pos"]),
    ("*", ["four"]),
])
def test_product(ops, inputs):
    _check(_b("Product", inputs, ops=ops))


@pytest.mark.parametrize("type_", ["Abs", "Sign", "Sqrt", "Norm"])
@pytest.mark.parametrize("src", ["a", "v", "z", "zs", "pos", "posv", "four"])
def test_unary_arithmetic(type_, src):
    if type_ == "Sqrt" and src in ("a", "v", "z"):
        src = {"a": "pos", "v": "posv", "z": "posv"}[src]
    # Norm's einsum sums the squares in a SIMD order of its own, which scalar code does not mimic
    vector = SOURCES[src].get("amplitude", SOURCES[src].get("slope", SOURCES[src].get("value")))
    _check(_b(type_, [src]), tol=ULP if type_ == "Norm" and isinstance(vector, list) else EXACT)


@pytest.mark.parametrize("n", [8, 9, 20, 130])
def test_sum_of_the_elements_of_a_long_vector_in_numpys_pairwise_order(n):
    values = np.random.default_rng(n).uniform(-3.0, 3.0, (2, n)).tolist()
    _check(_b("Sum", ["long"], signs="+"),
           extra={"long": {"type": "Sine", "amplitude": values[0], "bias": values[1], "frequency": 1.3}})


def test_sign_of_zero_is_positive_zero_in_both_backends():
    _check(_b("Sign", ["z"]), extra={"z": {"type": "Constant", "value": [0.0, -0.0, 3.0]}})


@pytest.mark.parametrize("exponent", [2.0, 3.0, 0.5, -1.0, 1.7, -2.0, 0.0, 1.0])
@pytest.mark.parametrize("src", ["pos", "posv", "poslong"])
def test_power(exponent, src):
    # numpy computes x ** 2, x ** 0.5 and x ** -1 by a shortcut for a scalar (stride-0)
    # exponent, which the interpreter has for a vector input with N = 1; otherwise its own pow
    exact = src != "pos" and exponent in (2.0, 0.5, -1.0, 0.0, 1.0)
    _check(_b("Power", [src], exponent=exponent), tol=EXACT if exact else ULP,
           batch_params={"blk.exponent": [exponent] * 3})


@pytest.mark.parametrize("src", ["pos", "posv", "poslong"])
def test_power_batch_with_different_exponents(src):
    _check(_b("Power", [src], exponent=2.0), tol=ULP, batch_params={"blk.exponent": [2.0, 1.5, -1.0]})


@pytest.mark.parametrize("function", ["min", "max"])
@pytest.mark.parametrize("n, inputs", [(2, ["a", "b"]), (2, ["v", "a"]), (3, ["w", "b", "v"]),
                                       (1, ["v"]), (1, ["a"]), (1, ["four"])])
def test_minmax(function, n, inputs):
    _check(_b("MinMax", inputs, function=function, n=n))


def test_minmax_propagates_nan_like_numpy():
    # a NaN input: numpy's minimum gives NaN whichever operand it is, so must the fused code
    # (made by a block: a NaN param is refused)
    text = _doc(_b("MinMax", ["nan", "a"], function="min", n=2), ["out"],
                {"nan": {"type": "Expression", "expression": "x * inf", "inputs": ["zs"]}})
    plan = compile(load_text(text, "<test>"))
    ref = Simulation(plan)
    fused = FusedSimulation(plan)
    assert np.isnan(ref.signal("blk.out")) and np.isnan(fused.signal("blk.out"))
    text = text.replace('"inputs": ["nan", "a"]', '"inputs": ["a", "nan"]')
    plan = compile(load_text(text, "<test>"))
    assert np.isnan(FusedSimulation(plan).signal("blk.out"))


@pytest.mark.parametrize("type_", ["Saturation", "DeadZone"])
@pytest.mark.parametrize("src, lower, upper", [
    ("a", -0.5, 0.8), ("v", -0.5, 0.8), ("v", [-0.5, -3.0, 0.0], [0.5, 0.0, 0.1]),
    ("a", [-0.5, -3.0, 0.0], [0.5, 0.0, 0.1]), ("b", 1.0, 1.0),
])
def test_saturation_and_dead_zone(type_, src, lower, upper):
    _check(_b(type_, [src], lower=lower, upper=upper),
           batch_params={"blk.lower": [lower, -2.0, -0.1], "blk.upper": [upper, 2.0, 0.9]}
           if not isinstance(lower, list) else None)


@pytest.mark.parametrize("src, bias", [("a", 0.25), ("v", 0.25), ("v", [1.0, 2.0, 3.0]), ("a", [1.0, 2.0, 3.0])])
def test_bias(src, bias):
    _check(_b("Bias", [src], bias=bias),
           batch_params={"blk.bias": [bias, [0.5, 0.0, -1.0], [-2.0, 1e-3, 7.0]]} if isinstance(bias, list) else
           {"blk.bias": [bias, -3.5, 1e-3]})


@pytest.mark.parametrize("signs, inputs", [("+-", ["a", "b"]), ("-+-", ["v", "a", "w"]), ("+", ["v"]), ("-", ["a"])])
def test_sum_and_gain_keep_their_emitters(signs, inputs):
    _check(_b("Sum", inputs, signs=signs))
    _check(_b("Gain", [inputs[0]], gain=[1.0, -2.0, 3.0] if inputs[0] == "v" else -2.5),
           batch_params={"blk.gain": [0.5, 2.0, -1.0]} if inputs[0] != "v" else None)


# -- trigonometric ------------------------------------------------------------------------------


@pytest.mark.parametrize("type_, tol", [("Sin", EXACT), ("Cos", EXACT), ("Tan", ULP), ("Asin", ULP),
                                        ("Acos", ULP), ("Atan", ULP)])
@pytest.mark.parametrize("src", ["unit", "unitv", "zs"])
def test_trigonometric(type_, tol, src):
    _check(_b(type_, [src]), tol=tol)


@pytest.mark.parametrize("y, x", [("a", "b"), ("v", "a"), ("b", "w"), ("v", "w"), ("zs", "b"), ("z", "z")])
def test_atan2(y, x):
    _check(_b("Atan2", [y, x]), tol=ULP)


# -- logic ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("op", ["<", "<=", ">", ">=", "==", "!="])
@pytest.mark.parametrize("inputs, constant", [(["big"], 0.32), (["v"], 0.2), (["a", "b"], None),
                                              (["v", "a"], None), (["b", "w"], None), (["z", "z"], None)])
def test_compare(op, inputs, constant):
    params = {"op": op} if constant is None else {"op": op, "constant": constant}
    _check(_b("Compare", inputs, **params),
           batch_params={"blk.constant": [constant, 0.31, -0.1]} if constant is not None else None)


BOOLS = {
    "p": {"type": "Compare", "op": ">", "constant": 0.0, "inputs": ["a"]},
    "q": {"type": "Compare", "op": "<", "constant": 1.05, "inputs": ["b"]},
    "r": {"type": "Compare", "op": ">=", "constant": 0.0, "inputs": ["v"]},
    "s": {"type": "Compare", "op": "<", "inputs": ["w", "v"]},
}


@pytest.mark.parametrize("op", ["and", "or", "xor"])
@pytest.mark.parametrize("inputs", [["p", "q"], ["r", "p"], ["p", "r", "s"], ["s", "r", "q", "p"]])
def test_logic(op, inputs):
    _check(_b("Logic", inputs, op=op, n=len(inputs)), extra=BOOLS)


@pytest.mark.parametrize("src", ["p", "r"])
def test_logic_not(src):
    _check(_b("Logic", [src], op="not"), extra=BOOLS)


@pytest.mark.parametrize("inputs", [["a", "p", "b"], ["v", "p", "w"], ["a", "r", "w"], ["v", "s", "b"]])
def test_switch(inputs):
    _check(_b("Switch", inputs), extra=BOOLS)


def test_the_fused_logic_blocks_give_bools():
    fused = _check(_b("Switch", ["v", "r", "w"]), extra=BOOLS)
    assert fused.signal("r.out").dtype == bool


# -- routing ------------------------------------------------------------------------------------


@pytest.mark.parametrize("inputs", [["a", "v"], ["v", "b", "w"], ["a"]])
def test_mux(inputs):
    _check(_b("Mux", inputs, n=len(inputs)))


@pytest.mark.parametrize("params, outs", [({"n": 3}, 3), ({"sizes": [1, 2]}, 2), ({"sizes": [3]}, 1),
                                          ({"sizes": [2, 1]}, 2)])
def test_demux(params, outs):
    _check(_b("Demux", ["v"], **params), outputs=[f"out{i + 1}" for i in range(outs)])


@pytest.mark.parametrize("indices", [1, [2, 0, 2], [0]])
def test_selector(indices):
    _check(_b("Selector", ["w"], indices=indices))


def test_routing_is_renaming_only():
    extra = {"d": _b("Demux", ["blk"], sizes=[1, 3]), "sel": _b("Selector", ["d.out2"], indices=[2, 0])}
    fused = _check(_b("Mux", ["v", "b"], n=2), extra=extra,
                   record={"d1": "d.out1", "d2": "d.out2", "sel": "sel"})
    step = fused.code.source.split("def record_now")[0].splitlines()
    renamed = [s for s in fused.plan.signals if s.block in ("blk", "d", "sel")]
    assert len(renamed) == 4
    for s in renamed:
        for i in range(s.size):
            (line,) = [x.strip() for x in step if x.strip().startswith(f"s{s.id}_{i} = ")]
            assert line.split(" = ", 1)[1].isidentifier(), line  # a plain rename, no computation


def test_terminator_emits_nothing():
    text = _doc({"type": "Terminator", "inputs": ["v"]}, [], {"g": _b("Gain", ["a"], gain=2.0)}, {"g": "g"})
    plan, ref, fused, out = _run_both(text)
    _no_fallback(plan, fused)
    _compare(ref, out, exact=True)


# -- Expression -------------------------------------------------------------------------------------

EXPRESSIONS = [
    # (expression, inputs, exact in scalar mode)
    ("2 * x + y ** 2 - abs(x)", {"x": "a", "y": "b"}, True),
    ("k * x + m / y", {"x": "v", "y": "pos"}, True),
    ("x % 0.7 + (-x) % 0.3 + x % -0.4", {"x": "a"}, True),
    ("x % y", {"x": "w", "y": "pos"}, True),
    ("x / y - y / x", {"x": "posv", "y": "a"}, True),
    ("x ** 2 + x ** 0.5 + x ** -1 + x ** 0 + x ** 1", {"x": "posv"}, True),
    ("x ** (1 / 2) * 2 ** 1", {"x": "pos"}, True),
    ("x ** 3 + x ** -2 + x ** 1.7", {"x": "posv"}, False),
    ("x ** k + x ** (k + 0.5)", {"x": "pos"}, False),
    ("x ** y", {"x": "pos", "y": "b"}, False),
    ("2 ** x + e ** x", {"x": "a"}, False),
    ("(x < y) * 2.0 + (x >= y) * 0.5 - (x == y)", {"x": "a", "y": "b"}, True),
    ("x < y <= z", {"x": "c", "y": "a", "z": "b"}, True),
    ("-1 < x < 1 != (y > 0.5)", {"x": "v", "y": "b"}, True),
    ("x if x > y else y * 2", {"x": "a", "y": "b"}, True),
    ("sqrt(x) if x >= 0 else -sqrt(-x)", {"x": "a"}, True),
    ("x > 0 and y > 0.5", {"x": "a", "y": "b"}, True),
    ("x and y or not z", {"x": "a", "y": "zs", "z": "b"}, True),
    ("not x > 0 or y < 1.05 and x < 1", {"x": "v", "y": "b"}, True),
    ("sin(x) + cos(y) + sqrt(z) + abs(-x) + sign(x - 0.2) + floor(3 * x) + ceil(y)",
     {"x": "v", "y": "b", "z": "posv"}, True),
    ("tan(x) + asin(u) + acos(u) + atan(x) + atan2(x, y)", {"x": "a", "u": "unit", "y": "b"}, False),
    ("sinh(x) + cosh(x) + tanh(x) + exp(x) + log(z) + log10(z) + hypot(x, y)", {"x": "a", "y": "b", "z": "pos"}, False),
    ("clip(x, -0.5, 0.6) + clip(x, y, 0.1) + clip(x, 0.3, -0.3)", {"x": "v", "y": "b"}, True),
    ("min(x) + max(x, y) + min(x, y, z, -0.2) + max(z, 0.1, y)", {"x": "v", "y": "a", "z": "w"}, True),
    ("deg(x) + rpm(y)", {"x": "a", "y": "v"}, True),
    ("x * (2 * pi) + sin(pi / 4) + tan(1.2) + (x < inf) + 1", {"x": "a"}, True),
    ("k * x + sin(k * y) * 3 + y ** 2", {"x": "v", "y": "a"}, True),
    ("True * x + (1 > 0) + False", {"x": "a"}, True),
    ("sign(x)", {"x": "z"}, True),
    ("x if True else y", {"x": "a", "y": "b"}, True),
    ("x > y", {"x": "v", "y": "a"}, True),
    ("+x - -y", {"x": "v", "y": "a"}, True),
]


@pytest.mark.parametrize("expression, inputs, exact", EXPRESSIONS, ids=[x[0] for x in EXPRESSIONS])
def test_expression(expression, inputs, exact):
    _check({"type": "Expression", "expression": expression, "inputs": inputs},
           tol=EXACT if exact else ULP, batch_params={"k": [1.5, 2.0, -0.5], "m": [-0.25, 0.5, 3.0]})


def test_expression_with_a_uniform_param_exponent_in_batch_mode():
    # k is 2.0 in every instance: numpy's x ** k is its general pow there (k is an array)
    _check({"type": "Expression", "expression": "x ** k + x ** (k - 1.5) + x ** -k", "inputs": {"x": "poslong"}},
           tol=ULP, batch_params={"k": [2.0, 2.0, 2.0]})


def test_expression_of_params_only():
    _check({"type": "Expression", "expression": "k * m + 1", "inputs": {}}, batch_params={"k": [1.0, 2.0, 3.0]})


def test_expression_untaken_branch_does_not_fault():
    # numpy computes sqrt(x) for x < 0 too (NaN, masked by where); the scalar code must not raise
    fused = _check({"type": "Expression", "expression": "sqrt(x) if x > 0 else 0 * x", "inputs": {"x": "v"}})
    assert "math.sqrt" in fused.code.source or fused.code.batch


def test_expression_scalar_subtrees_are_computed_once_per_vector_output():
    text = _doc({"type": "Expression", "expression": "v * sin(k * x) + w", "inputs": {"v": "v", "x": "a", "w": "w"}},
                ["out"])
    plan, ref, fused, out = _run_both(text)
    _compare(ref, out, exact=True)
    assert fused.code.source.split("def record_now")[0].count("math.sin((1.5 * ") == 1


def test_expression_with_bool_arithmetic_is_fused_as_numpy_computes_it():
    # numpy's True + True is True (logical or), True * False False: the traced code says so
    text = _doc({"type": "Expression", "expression": "(x > 0) + (y > 0) + (x > 0.5) * (y > 0.5)",
                 "inputs": {"x": "a", "y": "b"}}, ["out"])
    plan, ref, fused, out = _run_both(text)
    _no_fallback(plan, fused)
    _compare(ref, out, exact=True)
    assert out.column("out").max() == 1.0


def test_expression_computing_in_float16_is_called_through_numpy():
    # np.sin of a bool is a float16: generated code (float64) does not reproduce it, and says so
    text = _doc({"type": "Expression", "expression": "sin(x > 0) + x", "inputs": {"x": "a"}}, ["out"])
    plan, ref, fused, out = _run_both(text)
    (node,) = [nd for nd in plan.nodes if nd.path == "blk"]
    assert f"_b{node.index}.output(" in fused.code.source
    assert "float16" in node.block.untraced_reason(node.p)
    _compare(ref, out, exact=True)


@pytest.mark.parametrize("expression", [
    " + ".join(["x"] * 240), "- " * 240 + "x", "+ " * 400 + "x", " + ".join(["x"] * 120),
    "max(" * 10 + "x" + ", y)" * 10,
])
def test_expression_too_deep_for_one_line_is_fused_in_several(expression):
    text = _doc({"type": "Expression", "expression": expression, "inputs": {"x": "a", "y": "b"}
                 if "y" in expression else {"x": "a"}}, ["out"])
    plan, ref, sim, out = _run_both(text)
    _no_fallback(plan, sim)
    _compare(ref, out, exact=True)


# -- domain faults ------------------------------------------------------------------------------

FAULTS = [
    ("sqrt of a negative", _b("Sqrt", ["f"]), {"type": "Ramp", "slope": -1.0, "initial": 0.025}),
    ("division by zero", _b("Product", ["a", "f"], ops="*/"), {"type": "Ramp", "slope": -1.0, "initial": 0.02}),
    ("asin of 2", _b("Asin", ["f"]), {"type": "Ramp", "slope": 50.0, "initial": 0.0}),
    ("negative base, fractional exponent", _b("Power", ["f"], exponent=1.5),
     {"type": "Ramp", "slope": -1.0, "initial": 0.025}),
    ("negative base, exponent 0.5", _b("Power", ["f"], exponent=0.5),
     {"type": "Ramp", "slope": -1.0, "initial": 0.025}),
    ("log of zero", {"type": "Expression", "expression": "log(x)", "inputs": {"x": "f"}},
     {"type": "Ramp", "slope": -1.0, "initial": 0.02}),
]


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("what, block, source", FAULTS, ids=[f[0] for f in FAULTS])
def test_domain_faults_are_reported_like_the_interpreter(what, block, source, n):
    # the fault is first met at a step's start t_k (no state, no solver stages)
    text = _doc(block, ["out"], {"f": source})
    batch = None if n == 1 else [{}, {"f.slope": 0.0}, {"f.slope": 0.0}]
    plan = compile(load_text(text, "<test>"), batch=batch)
    with pytest.raises(SimulationFault) as ref:
        Simulation(plan).run()
    fused = FusedSimulation(plan)
    _no_fallback(plan, fused)
    with pytest.raises(SimulationFault) as got:
        fused.run()
    assert (got.value.block, got.value.port) == (ref.value.block, ref.value.port) == ("blk", "out")
    assert (got.value.t, got.value.step) == (ref.value.t, ref.value.step)
    assert got.value.step >= 2  # not at the first step: the earlier ones ran fused


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("what, block, source", FAULTS, ids=[f[0] for f in FAULTS])
def test_domain_faults_met_inside_a_solver_stage(what, block, source, n):
    # an integrator downstream: RK4's stages evaluate the block between the steps' t_k
    text = _doc(block, ["out"], {"f": source, "x": {"type": "Integrator", "inputs": ["blk"]}}, {"x": "x"})
    batch = None if n == 1 else [{}, {"f.slope": 0.0}, {"f.slope": 0.0}]
    plan = compile(load_text(text, "<test>"), batch=batch)
    with pytest.raises(SimulationFault) as ref:
        Simulation(plan).run()
    fused = FusedSimulation(plan)
    _no_fallback(plan, fused)
    with pytest.raises(SimulationFault) as got:
        fused.run()
    assert (got.value.block, got.value.port, got.value.t) == (ref.value.block, ref.value.port, ref.value.t)
    assert ref.value.step >= 2
