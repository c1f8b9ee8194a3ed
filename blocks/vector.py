"""Vector and 3-D geometry blocks: CrossProduct, DotProduct, Normalize, RotationMatrix,
MatrixVector, MatrixProduct, Vee.

Matrices travel as vectors of n * n values in row-major order (``A[i][j]`` is element
``i * n + j``), so a `Mux` of three row vectors builds a 3 x 3 matrix, and a `Mux` of three
column vectors builds its transpose. Every operation is written out element by element.
"""
from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from blockrun.engine import Block, Boolean, ParamsModel, Port, ShapeError, register
from blockrun.engine.model.block import shape_text


class _NoParams(ParamsModel):
    pass


class _TransposeParams(ParamsModel):
    transpose: Boolean = Field(False, description="use the transpose of the matrix [-]")


class _ProductParams(ParamsModel):
    transpose_a: Boolean = Field(False, description="use the transpose of a [-]")
    transpose_b: Boolean = Field(False, description="use the transpose of b [-]")


def _vector_shape(shape, port: str):
    if shape is not None and len(shape) != 1:
        raise ShapeError(f"{port} is a {shape_text(tuple(shape))}; expected a vector", port,
                         "use a Mux to build a vector")


def _side(shape, port: str) -> int | None:
    """n of a square matrix port holding n * n values; None while unknown."""
    if shape is None:
        return None
    _vector_shape(shape, port)
    n = math.isqrt(shape[0])
    if n * n != shape[0]:
        raise ShapeError(f"{port} is a vector of {shape[0]}, not a square matrix (n * n values, row-major)",
                         port, "a 3 x 3 matrix is a vector of 9: its rows one after another")
    return n


def _entry(m: np.ndarray, n: int, i: int, j: int, transposed: bool) -> np.ndarray:
    """Element (i, j) of the row-major n x n matrices m (N, n * n), or of their transposes."""
    return m[:, j * n + i] if transposed else m[:, i * n + j]


@register
class CrossProduct(Block):
    """Cross product of two 3-vectors: ``out = a x b``.

    ``out = (a2 b3 - a3 b2, a3 b1 - a1 b3, a1 b2 - a2 b1)``.
    Ports: ``a``, ``b`` (float, vectors of 3) -> ``out`` (float, vector of 3). Units: the
    product of those of a and b.
    """

    family = "vector"
    inputs = (Port("a", shape=(3,)), Port("b", shape=(3,)))
    outputs = (Port("out", shape=(3,)),)
    Params = _NoParams

    def output(self, t, u, x, xd, p):
        a, b = u
        return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                         a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


@register
class DotProduct(Block):
    """Dot product of two vectors of the same length: ``out = sum_j a_j b_j``.

    Ports: ``a``, ``b`` (float, vectors of n) -> ``out`` (float, scalar). Units: the product
    of those of a and b.
    """

    family = "vector"
    inputs = (Port("a"), Port("b"))
    outputs = (Port("out", shape=()),)
    Params = _NoParams

    def infer_shapes(self, in_shapes):
        a, b = in_shapes
        _vector_shape(a, "a")
        _vector_shape(b, "b")
        if a is not None and b is not None and tuple(a) != tuple(b):
            raise ShapeError(f"a is a {shape_text(tuple(a))} but b is a {shape_text(tuple(b))}", "b",
                             "give both inputs the same length")
        return [()]

    def output(self, t, u, x, xd, p):
        a, b = u
        total = a[:, 0] * b[:, 0]
        for j in range(1, a.shape[1]):  # left to right, as a hand-written loop adds
            total = total + a[:, j] * b[:, j]
        return total


@register
class Normalize(Block):
    """Unit vector along the input: ``out = in / |in|``, ``|in| = sqrt(sum_j in_j^2)``.

    A zero input has no direction: it gives NaN, which the engine reports as a runtime fault
    naming this block and the time. Ports: ``in`` (float, vector of n) -> ``out`` (float,
    vector of n). Units: none (the output is dimensionless, [1]).
    """

    family = "vector"
    inputs = (Port("in"),)
    outputs = (Port("out", unit="1"),)
    Params = _NoParams

    def infer_shapes(self, in_shapes):
        _vector_shape(in_shapes[0], "in")
        return [None if in_shapes[0] is None else tuple(in_shapes[0])]

    def output(self, t, u, x, xd, p):
        v = u[0]
        sq = v[:, 0] * v[:, 0]
        for j in range(1, v.shape[1]):
            sq = sq + v[:, j] * v[:, j]
        with np.errstate(invalid="ignore", divide="ignore"):  # 0 / 0 -> NaN: reported as a fault
            return v / np.sqrt(sq)[:, None]


@register
class RotationMatrix(Block):
    """Rotation matrix of a unit quaternion ``q = (w, x, y, z)``, row-major: ``out = R(q)``.

    ``R = [[1 - 2(y^2 + z^2), 2(x y - w z), 2(x z + w y)],
           [2(x y + w z), 1 - 2(x^2 + z^2), 2(y z - w x)],
           [2(x z - w y), 2(y z + w x), 1 - 2(x^2 + y^2)]]``
    computed from q / |q| (a quaternion that drifted off unit length still gives a rotation).
    With `QuadcopterRigidBody`'s quaternion, R maps body to world: its columns are X_B, Y_B,
    Z_B in world coordinates (the third, elements 2, 5, 8, is the thrust axis).
    Ports: ``quaternion`` (float, vector of 4: w, x, y, z [1]) -> ``out`` (float, vector of 9,
    the rows of R one after another [1]).
    """

    family = "vector"
    inputs = (Port("quaternion", shape=(4,), unit="1"),)
    outputs = (Port("out", shape=(9,), unit="1"),)
    Params = _NoParams

    def output(self, t, u, x, xd, p):
        q = u[0]
        norm = np.sqrt(q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2] + q[:, 3] * q[:, 3])
        w, qx, qy, qz = (q[:, i] / norm for i in range(4))
        return np.stack([1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - w * qz), 2.0 * (qx * qz + w * qy),
                         2.0 * (qx * qy + w * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - w * qx),
                         2.0 * (qx * qz - w * qy), 2.0 * (qy * qz + w * qx), 1.0 - 2.0 * (qx * qx + qy * qy)],
                        axis=1)


@register
class MatrixVector(Block):
    """3 x 3 matrix times 3-vector: ``out = A v`` (or ``out = A^T v`` with ``transpose``).

    ``out_i = sum_j A[i][j] v_j``; A is given as a vector of 9 values in row-major order.
    Ports: ``matrix`` (float, vector of 9) and ``vector`` (float, vector of 3) -> ``out``
    (float, vector of 3). Units: the product of those of A and v.
    """

    example = {"transpose": False}

    family = "vector"
    inputs = (Port("matrix", shape=(9,)), Port("vector", shape=(3,)))
    outputs = (Port("out", shape=(3,)),)
    Params = _TransposeParams

    def output(self, t, u, x, xd, p):
        m, v = u
        tr = self.params.transpose
        rows = []
        for i in range(3):
            acc = _entry(m, 3, i, 0, tr) * v[:, 0]
            for j in range(1, 3):
                acc = acc + _entry(m, 3, i, j, tr) * v[:, j]
            rows.append(acc)
        return np.stack(rows, axis=1)


@register
class MatrixProduct(Block):
    """Product of two square matrices: ``out = A B`` (``transpose_a``: A^T B; ``transpose_b``: A B^T).

    ``out[i][j] = sum_k A[i][k] B[k][j]``; matrices are n x n, each a vector of n * n values in
    row-major order. Ports: ``a``, ``b`` (float, vectors of n * n) -> ``out`` (float, vector of
    n * n). Units: the product of those of A and B.
    """

    family = "vector"
    inputs = (Port("a"), Port("b"))
    outputs = (Port("out"),)
    Params = _ProductParams

    def infer_shapes(self, in_shapes):
        na, nb = _side(in_shapes[0], "a"), _side(in_shapes[1], "b")
        if na is not None and nb is not None and na != nb:
            raise ShapeError(f"a is {na} x {na} but b is {nb} x {nb}", "b", "give two matrices of the same size")
        n = na if na is not None else nb
        return [None if n is None else (n * n,)]

    def output(self, t, u, x, xd, p):
        a, b = u
        n = math.isqrt(a.shape[1])
        ta, tb = self.params.transpose_a, self.params.transpose_b
        cells = []
        for i in range(n):
            for j in range(n):
                acc = _entry(a, n, i, 0, ta) * _entry(b, n, 0, j, tb)
                for k in range(1, n):
                    acc = acc + _entry(a, n, i, k, ta) * _entry(b, n, k, j, tb)
                cells.append(acc)
        return np.stack(cells, axis=1)


@register
class Vee(Block):
    """The vee map of the skew-symmetric part of a 3 x 3 matrix: ``out = vee((A - A^T) / 2)``.

    ``out = ((A32 - A23) / 2, (A13 - A31) / 2, (A21 - A12) / 2)`` (1-based indices), the vector
    w with ``hat(w) w' = w x w'`` for a skew matrix. With A = Rd^T R it is the attitude error
    e_R of Lee, Leok and McClamroch (2010). Ports: ``in`` (float, vector of 9: A row-major) ->
    ``out`` (float, vector of 3). Units: those of A.
    """

    family = "vector"
    inputs = (Port("in", shape=(9,)),)
    outputs = (Port("out", shape=(3,)),)
    Params = _NoParams

    def output(self, t, u, x, xd, p):
        a = u[0]
        return np.stack([0.5 * (a[:, 7] - a[:, 5]), 0.5 * (a[:, 2] - a[:, 6]), 0.5 * (a[:, 3] - a[:, 1])], axis=1)
