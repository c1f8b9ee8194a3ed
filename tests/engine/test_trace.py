"""The tracer (engine/model/trace.py) and the code it gives (engine/plan/tracegen.py): numpy's results,
bit for bit, from the generated scalar and batch code; clear errors for what cannot be traced."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from blockrun.engine import ops
from blockrun.engine.model.trace import TraceError, refs, traced_param
from blockrun.engine.plan.tracegen import _Renderer


class _Gen:
    """The part of the code generator a renderer uses."""

    def __init__(self, batch: bool, n: int) -> None:
        self.batch, self.lines, self.count = batch, [], 0
        self.plan = SimpleNamespace(n=n)
        self.globals: dict = {"np": np, "math": math, "_nan": math.nan, "_inf": math.inf}

    def fresh(self) -> str:
        self.count += 1
        return f"_v{self.count}"

    def emit(self, line: str) -> None:
        self.lines.append(line)

    def constant(self, column) -> str:
        name = f"_c{len(self.globals)}"
        self.globals[name] = np.array(column)
        return name

    def bind_global(self, prefix: str, value) -> str:
        return self.constant(value)


def _run(fn, values: np.ndarray, batch: bool, *params: np.ndarray) -> np.ndarray:
    """fn traced on a (N, n) input and rendered in the given mode, evaluated on `values`."""
    n, width = values.shape
    gen = _Gen(batch, n)
    names = [f"a{j}" for j in range(width)]
    out = fn(refs(names, (width,), np.float64, n), *[traced_param(p, n) for p in params])
    cells = list(np.broadcast_to(out.cells, (1,) + out.shape[1:]).reshape(-1))
    renderer = _Renderer(gen, cells)
    texts = [renderer.render(c)[0] for c in cells]
    body = "\n".join(f"    {line}" for line in gen.lines)
    src = f"def f({', '.join(names)}):\n{body}\n    return ({', '.join(texts)},)\n"
    exec(src, gen.globals)
    if batch:
        with np.errstate(all="ignore"):  # numpy's inf - inf is NaN, with a warning
            cols = gen.globals["f"](*[values[:, j] for j in range(width)])
        return np.stack([np.broadcast_to(c, (n,)) for c in cols], axis=1)
    return np.array([gen.globals["f"](*row.tolist()) for row in values])


VALUES = np.array([[0.3, -1.5, 2.0, 0.0], [-0.0, 4.0, -2.5, 1.0], [np.inf, 0.5, 1e-300, -3.0]])
FUNCTIONS = {
    "arithmetic": lambda a: (a * 3.0 - a / 7.0) % 1.5 + (-a) ** 2,
    "min max sign": lambda a: np.minimum(a, 0.5) + np.maximum(a, -1.0) * np.sign(a),
    "clip lower > upper": lambda a: np.clip(a, 0.3, -0.3) + np.clip(a, -1.0, 1.0),
    "where and compare": lambda a: np.where((a > 0.0) & (a < 3.0), a, -a) + (a >= 1.0),
    "sum in numpy's order": lambda a: np.concatenate([a, a * 1.1, a * 1.3, a * 1.7, a * 1.9], axis=1).sum(axis=1),
    "ops.dot and total": lambda a: ops.dot(np.array([1.0, 0.0, -1.0, 2.5]), a) + ops.total(a * a),
    "bool arithmetic": lambda a: ((a > 0) + (a > 1)) * (a < 2) * 1.0,
}


@pytest.mark.parametrize("batch", [False, True], ids=["scalar", "batch"])
@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_generated_code_equals_numpy_bit_for_bit(name, batch):
    fn = FUNCTIONS[name]
    with np.errstate(all="ignore"):
        want = np.asarray(fn(VALUES), dtype=float).reshape(len(VALUES), -1)
    rows = VALUES if batch or name != "arithmetic" else VALUES[:2]  # inf % 1.5 raises in Python
    got = _run(fn, rows, batch).astype(float).reshape(len(rows), -1)
    np.testing.assert_array_equal(got, want[:len(rows)])


def test_power_of_a_param_array_avoids_numpy_shortcut_in_batch_code():
    x = np.random.default_rng(3).uniform(0.1, 3.0, (64, 1))
    k = np.full((64, 1), 2.0)  # a bound param: numpy's general pow, not its square shortcut
    want = np.power(x, k)
    np.testing.assert_array_equal(_run(lambda a, kk: np.power(a, kk), x, True, k), want)


def test_a_multi_use_value_is_computed_once():
    gen = _Gen(False, 1)
    a = refs(["a0"], (), np.float64, 1)
    s = np.sin(a)
    out = s * s + s
    _Renderer(gen, [out.cells[0]]).render(out.cells[0])
    assert sum("math.sin" in line for line in gen.lines) == 1


@pytest.mark.parametrize("fn, match", [
    (lambda a: a if a > 0 else -a, "branches on a signal"),
    (lambda a: a[0], "batch axis"),
    (lambda a: a.sum(axis=0), "batch axis"),
    (lambda a: np.linalg.norm(a, axis=1), "cannot be traced"),
])
def test_what_cannot_be_traced_is_refused_with_a_reason(fn, match):
    with pytest.raises(TraceError, match=match):
        fn(refs(["a0", "a1"], (2,), np.float64, 3))


def test_a_batch_array_never_broadcasts_its_batch_axis_against_an_element_axis():
    scalar = refs(["a0"], (), np.float64, 3)        # (N,)
    vector = refs(["b0", "b1", "b2"], (3,), np.float64, 3)  # (N, 3)
    with pytest.raises(TraceError, match="lift"):
        scalar + vector


def test_a_tuple_of_per_instance_params_traces_per_instance():
    # AttitudeEstimator binds its heading reference as a tuple (h0x, h0y) of (N,) arrays: each
    # must become a traced batch value, not a constant array the length of the batch
    hx, hy = traced_param((np.array([0.6, 0.8]), np.array([0.5, 0.5])), 2)
    assert hx.batched and hx.cells[0].op == "col" and hy.cells[0].op == "lit"


def test_a_batch_of_quad_fl_sensors_runs_on_fused_code_as_on_the_interpreter():
    from blockrun.engine import FusedSimulation, Simulation, compile, load
    plan = compile(load("diagrams/quad_fl_sensors.yaml"), batch=[{"m": "5.1"}, {"m": "4.9", "seed": "3"}],
                   t_end=0.2)
    fused, reference = FusedSimulation(plan).run(), Simulation(plan).run()
    for i in range(2):
        assert np.array_equal(fused.table(i), reference.table(i))
