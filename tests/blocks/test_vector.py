"""Vector and 3-D geometry blocks: CrossProduct, DotProduct, Normalize, RotationMatrix,
MatrixVector, MatrixProduct, Vee, against hand values, numpy and scipy's rotations."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from blockrun.engine import DiagramError, Simulation, SimulationFault, compile, load_text
from blockrun.engine.backends.fused import FusedSimulation
from blockrun.engine.testing import BlockUnderTest

RNG = np.random.default_rng(12)


def test_cross_product_hand_values_and_batch():
    b = BlockUnderTest("CrossProduct", in_shapes=[(3,), (3,)])
    np.testing.assert_array_equal(b.output([1, 0, 0], [0, 1, 0]), [0, 0, 1])
    np.testing.assert_array_equal(b.output([0, 0, 1], [1, 0, 0]), [0, 1, 0])
    np.testing.assert_array_equal(b.output([1, 2, 3], [4, 5, 6]), [-3, 6, -3])
    a, c = RNG.normal(size=3), RNG.normal(size=3)
    np.testing.assert_allclose(b.output(a, c), np.cross(a, c), rtol=1e-15)
    BlockUnderTest.batch_invariant("CrossProduct", [{}, {}, {}], in_shapes=[(3,), (3,)],
                                   inputs=[[RNG.normal(size=3), RNG.normal(size=3)] for _ in range(3)])


def test_dot_product_of_vectors_of_any_length():
    assert BlockUnderTest("DotProduct", in_shapes=[(3,), (3,)]).output([1, 2, 3], [4, 5, 6]) == 32.0
    assert BlockUnderTest("DotProduct", in_shapes=[(2,), (2,)]).output([3, 4], [-4, 3]) == 0.0
    a, c = RNG.normal(size=5), RNG.normal(size=5)
    assert BlockUnderTest("DotProduct", in_shapes=[(5,), (5,)]).output(a, c) == pytest.approx(a @ c, rel=1e-14)
    BlockUnderTest.batch_invariant("DotProduct", [{}, {}], in_shapes=[(4,), (4,)],
                                   inputs=[[RNG.normal(size=4), RNG.normal(size=4)] for _ in range(2)])


def test_normalize_gives_a_unit_vector():
    b = BlockUnderTest("Normalize", in_shapes=[(3,)])
    np.testing.assert_allclose(b.output([3.0, 0.0, -4.0]), [0.6, 0.0, -0.8], rtol=1e-15)
    v = RNG.normal(size=3)
    np.testing.assert_allclose(b.output(v), v / np.linalg.norm(v), rtol=1e-15)
    assert np.isnan(b.output([0.0, 0.0, 0.0])).all()  # no direction: NaN, a runtime fault in a run
    BlockUnderTest.batch_invariant("Normalize", [{}, {}], in_shapes=[(2,)], inputs=[[[1.0, 1.0]], [[0.0, -2.0]]])


@pytest.mark.parametrize("seed", range(4))
def test_rotation_matrix_equals_scipy_and_is_orthonormal(seed):
    q = np.random.default_rng(seed).normal(size=4)  # any length: normalised first
    out = BlockUnderTest("RotationMatrix", in_shapes=[(4,)]).output(q)
    w, x, y, z = q / np.linalg.norm(q)
    ref = Rotation.from_quat([x, y, z, w]).as_matrix()  # scipy: scalar last
    np.testing.assert_allclose(out.reshape(3, 3), ref, atol=1e-15)
    np.testing.assert_allclose(out.reshape(3, 3) @ out.reshape(3, 3).T, np.eye(3), atol=1e-14)


def test_rotation_matrix_of_a_quarter_turn_about_z():
    h = math.sqrt(0.5)
    out = BlockUnderTest("RotationMatrix", in_shapes=[(4,)]).output([h, 0.0, 0.0, h])
    np.testing.assert_allclose(out, [0, -1, 0, 1, 0, 0, 0, 0, 1], atol=1e-15)  # X_B -> Y, Y_B -> -X


@pytest.mark.parametrize("transpose", [False, True])
def test_matrix_vector_equals_numpy(transpose):
    a, v = RNG.normal(size=(3, 3)), RNG.normal(size=3)
    b = BlockUnderTest("MatrixVector", {"transpose": transpose}, in_shapes=[(9,), (3,)])
    np.testing.assert_allclose(b.output(a.reshape(-1), v), (a.T if transpose else a) @ v, rtol=1e-13)
    diagonal = BlockUnderTest("MatrixVector", in_shapes=[(9,), (3,)])
    np.testing.assert_array_equal(diagonal.output([1, 2, 0, 3, 4, 0, 0, 0, 2], [1, -1, 3]), [-1, -1, 6])
    BlockUnderTest.batch_invariant("MatrixVector", [{"transpose": transpose}] * 2, in_shapes=[(9,), (3,)],
                                   inputs=[[RNG.normal(size=9), RNG.normal(size=3)] for _ in range(2)])


@pytest.mark.parametrize("ta, tb", [(False, False), (True, False), (False, True), (True, True)])
def test_matrix_product_equals_numpy(ta, tb):
    a, c = RNG.normal(size=(3, 3)), RNG.normal(size=(3, 3))
    b = BlockUnderTest("MatrixProduct", {"transpose_a": ta, "transpose_b": tb}, in_shapes=[(9,), (9,)])
    ref = (a.T if ta else a) @ (c.T if tb else c)
    np.testing.assert_allclose(b.output(a.reshape(-1), c.reshape(-1)).reshape(3, 3), ref, rtol=1e-13)
    BlockUnderTest.batch_invariant("MatrixProduct", [{"transpose_a": ta, "transpose_b": tb}] * 2,
                                   in_shapes=[(4,), (4,)], inputs=[[RNG.normal(size=4), RNG.normal(size=4)]] * 2)


def test_vee_of_a_skew_matrix_and_of_the_skew_part():
    w = np.array([0.3, -1.2, 2.0])
    hat = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    b = BlockUnderTest("Vee", in_shapes=[(9,)])
    np.testing.assert_allclose(b.output(hat.reshape(-1)), w, rtol=1e-15)
    sym = RNG.normal(size=(3, 3))
    np.testing.assert_allclose(b.output((hat + sym + sym.T).reshape(-1)), w, rtol=1e-13)  # the symmetric part drops
    # Lee et al.'s attitude error: a rotation by a small angle about X_B gives e_R ~ (angle, 0, 0)
    r = Rotation.from_rotvec([0.01, 0.0, 0.0]).as_matrix()
    np.testing.assert_allclose(b.output(r.reshape(-1)), [math.sin(0.01), 0, 0], atol=1e-15)


GEOMETRY = """\
blockrun: 1
simulation: {t_end: 0.01, dt: 0.01}
blocks:
  a: {type: Constant, value: [1.0, 2.0, 2.0]}
  b: {type: Constant, value: [0.0, 0.0, 1.0]}
  unit: {type: Normalize, inputs: [a]}
  cross: {type: CrossProduct, inputs: [unit, b]}
  dot: {type: DotProduct, inputs: [unit, b]}
  q: {type: Constant, value: [0.0, 1.0, 0.0, 0.0]}
  R: {type: RotationMatrix, inputs: [q]}
  Ra: {type: MatrixVector, inputs: [R, a]}
  RR: {type: MatrixProduct, inputs: [R, R]}
  e: {type: Vee, inputs: [RR]}
record: [cross, dot, Ra, e]
"""


def test_in_a_diagram():
    rec = Simulation(compile(load_text(GEOMETRY))).run()
    np.testing.assert_allclose(rec["cross"][0], [2 / 3, -1 / 3, 0.0], atol=1e-15)
    assert rec["dot"][0] == pytest.approx(2 / 3, rel=1e-15)
    np.testing.assert_allclose(rec["Ra"][0], [1.0, -2.0, -2.0], atol=1e-15)  # half a turn about X
    np.testing.assert_allclose(rec["e"][0], 0.0, atol=1e-15)  # R R = I


@pytest.mark.parametrize("change, message", [
    ("b: {type: Constant, value: [0.0, 1.0]}", "expects a vector of 3"),
    ("R: {type: RotationMatrix, inputs: [a]}", "expects a vector of 4"),
    ("Ra: {type: MatrixVector, inputs: [a, a]}", "expects a vector of 9"),
    ("Ra: {type: MatrixVector, inputs: [R, q]}", "expects a vector of 3"),
    ("RR: {type: MatrixProduct, inputs: [a, R]}", "not a square matrix"),
    ("RR: {type: MatrixProduct, inputs: [R, q]}", "a is 3 x 3 but b is 2 x 2"),
    ("dot: {type: DotProduct, inputs: [unit, q]}", "a is a vector of 3 but b is a vector of 4"),
])
def test_shape_errors_are_located(change, message):
    key = change.split(":")[0]
    lines = ["  " + change if line.startswith(f"  {key}:") else line for line in GEOMETRY.splitlines()]
    text = "\n".join(lines) + "\n"
    if "b: {type: Constant, value: [0.0, 1.0]}" in text:
        text = text.replace("record: [cross, dot, Ra, e]", "record: [cross, Ra, e]").replace(
            "  dot: {type: DotProduct, inputs: [unit, b]}\n", "")
    with pytest.raises(DiagramError, match=message) as err:
        compile(load_text(text))
    assert err.value.loc.line > 0


def test_normalize_of_zero_is_a_runtime_fault_naming_the_block():
    text = GEOMETRY.replace("value: [1.0, 2.0, 2.0]", "value: [0.0, 0.0, 0.0]")
    with pytest.raises(SimulationFault) as err:
        Simulation(compile(load_text(text))).run()
    assert err.value.block == "unit"


def test_fused_backend_equals_the_interpreter():
    ref = Simulation(compile(load_text(GEOMETRY))).run()
    fused = FusedSimulation(compile(load_text(GEOMETRY))).run()
    for name in ("cross", "dot", "Ra", "e"):
        np.testing.assert_array_equal(fused[name], ref[name])
