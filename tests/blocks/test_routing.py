"""Routing blocks against hand-computed values: scalar, vector, batched, validation, shapes."""
from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from pydantic import ValidationError

from blockrun.engine import ShapeError
from blockrun.engine.testing import BlockUnderTest as B


def in_names(b: B) -> list[str]:
    return [p.name for p in b.block.input_ports()]


def out_names(b: B) -> list[str]:
    return [p.name for p in b.block.output_ports()]


# -- Mux -----------------------------------------------------------------------------------------

def test_mux_scalars():
    b = B("Mux")
    assert in_names(b) == ["in1", "in2"]
    assert b.out_shapes == [(2,)]
    assert_array_equal(b.output(1.0, 2.0), [1.0, 2.0])


def test_mux_mixed_scalars_and_vectors():
    b = B("Mux", n=3, in_shapes=[(), (3,), (2,)])
    assert b.out_shapes == [(6,)]
    assert_array_equal(b.output(1.0, [2, 3, 4], [5, 6]), [1, 2, 3, 4, 5, 6])


def test_mux_single_scalar_gives_vector_of_one():
    b = B("Mux", n=1)
    assert b.out_shapes == [(1,)]
    assert_array_equal(b.output(7.0), [7.0])


def test_mux_unknown_input_gives_unknown_output():
    assert B("Mux").block.infer_shapes([(), None]) == [None]


def test_mux_batched():
    b = B("Mux", [{"n": 2}] * 3, in_shapes=[(2,), ()])
    out = b.output_batch(np.array([[1, 2], [3, 4], [5, 6]]), np.array([10, 20, 30]))[0]
    assert_array_equal(out, [[1, 2, 10], [3, 4, 20], [5, 6, 30]])
    B.batch_invariant("Mux", [{"n": 2}] * 3, inputs=[[[1, 2], 3.0], [[4, 5], 6.0], [[7, 8], 9.0]],
                      in_shapes=[(2,), ()])


@pytest.mark.parametrize("n", [0, -1])
def test_mux_rejects_n_below_one(n):
    with pytest.raises(ValidationError, match="at least 1"):
        B("Mux", n=n)


# -- Demux ---------------------------------------------------------------------------------------

def test_demux_equal_pieces():
    b = B("Demux", in_shapes=[(4,)])
    assert out_names(b) == ["out1", "out2"]
    assert b.out_shapes == [(2,), (2,)]
    a, c = b.output([1, 2, 3, 4])
    assert_array_equal(a, [1, 2])
    assert_array_equal(c, [3, 4])


def test_demux_pieces_of_one_are_scalars():
    b = B("Demux", n=3, in_shapes=[(3,)])
    assert b.out_shapes == [(), (), ()]
    assert b.output([7.0, 8.0, 9.0]) == (7.0, 8.0, 9.0)


def test_demux_sizes():
    b = B("Demux", sizes=[1, 3, 2], in_shapes=[(6,)])
    assert out_names(b) == ["out1", "out2", "out3"]
    assert b.out_shapes == [(), (3,), (2,)]
    a, c, d = b.output([1, 2, 3, 4, 5, 6])
    assert a == 1.0
    assert_array_equal(c, [2, 3, 4])
    assert_array_equal(d, [5, 6])


def test_demux_sizes_known_without_input():
    b = B("Demux", sizes=[2, 1], in_shapes=[(3,)])
    assert b.block.infer_shapes([None]) == [(2,), ()]
    assert B("Demux", in_shapes=[(4,)]).block.infer_shapes([None]) == [None, None]


def test_demux_single_output():
    b = B("Demux", n=1, in_shapes=[(3,)])
    assert b.out_shapes == [(3,)]
    assert_array_equal(b.output([1, 2, 3]), [1, 2, 3])


def test_demux_batched():
    b = B("Demux", [{"sizes": [1, 2]}] * 3, in_shapes=[(3,)])
    a, c = b.output_batch(np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9]]))
    assert_array_equal(a, [1, 4, 7])
    assert_array_equal(c, [[2, 3], [5, 6], [8, 9]])
    B.batch_invariant("Demux", [{"n": 2}] * 3, inputs=[[[1, 2, 3, 4]], [[5, 6, 7, 8]], [[0, 0, 1, 1]]],
                      in_shapes=[(4,)])


def test_demux_outputs_do_not_alias_input():
    b = B("Demux", sizes=[1, 2], in_shapes=[(3,)])
    u = np.array([[1.0, 2.0, 3.0]])
    for out in b.block.output(0.0, (u,), None, None, b.p):
        assert not np.shares_memory(out, u)


def test_demux_split_does_not_divide():
    with pytest.raises(ShapeError) as exc:
        B("Demux", n=3, in_shapes=[(4,)])
    assert exc.value.port == "in"
    assert "vector of 4" in exc.value.message and "divisible by 3" in exc.value.message


def test_demux_sizes_do_not_add_up():
    with pytest.raises(ShapeError) as exc:
        B("Demux", sizes=[2, 2], in_shapes=[(5,)])
    assert exc.value.port == "in"
    assert "expected a vector of 4" in exc.value.message


def test_demux_scalar_input():
    with pytest.raises(ShapeError, match="expected a vector") as exc:
        B("Demux", n=1)
    assert exc.value.port == "in"


@pytest.mark.parametrize("kw", [{"n": 0}, {"sizes": []}, {"sizes": [2, 0]}, {"sizes": [1, -1]},
                                {"n": 3, "sizes": [1, 2]}])
def test_demux_rejects_bad_params(kw):
    with pytest.raises(ValidationError):
        B("Demux", **kw)


def test_demux_n_agreeing_with_sizes_is_accepted():
    assert B("Demux", n=2, sizes=[1, 2], in_shapes=[(3,)]).out_shapes == [(), (2,)]


# -- Selector ------------------------------------------------------------------------------------

def test_selector_int_gives_scalar():
    b = B("Selector", indices=2, in_shapes=[(4,)])
    assert b.out_shapes == [()]
    assert b.output([10, 11, 12, 13]) == 12.0
    assert B("Selector", indices=0, in_shapes=[(4,)]).output([10, 11, 12, 13]) == 10.0


def test_selector_list_gives_vector():
    b = B("Selector", indices=[3, 0, 3], in_shapes=[(4,)])
    assert b.out_shapes == [(3,)]
    assert_array_equal(b.output([10, 11, 12, 13]), [13, 10, 13])
    b = B("Selector", indices=[1], in_shapes=[(2,)])
    assert b.out_shapes == [(1,)]
    assert_array_equal(b.output([5, 6]), [6])


def test_selector_shape_known_without_input():
    assert B("Selector", indices=[0, 1], in_shapes=[(2,)]).block.infer_shapes([None]) == [(2,)]


def test_selector_batched():
    b = B("Selector", [{"indices": [2, 1]}] * 3, in_shapes=[(3,)])
    out = b.output_batch(np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9]]))[0]
    assert_array_equal(out, [[3, 2], [6, 5], [9, 8]])
    B.batch_invariant("Selector", [{"indices": 1}] * 3, inputs=[[[1, 2]], [[3, 4]], [[5, 6]]],
                      in_shapes=[(2,)])


def test_selector_output_does_not_alias_input():
    b = B("Selector", indices=1, in_shapes=[(3,)])
    u = np.array([[1.0, 2.0, 3.0]])
    assert not np.shares_memory(b.block.output(0.0, (u,), None, None, b.p), u)


def test_selector_index_out_of_range():
    with pytest.raises(ShapeError) as exc:
        B("Selector", indices=[0, 3], in_shapes=[(3,)])
    assert exc.value.port == "in"
    assert "index 3" in exc.value.message and "vector of 3" in exc.value.message
    with pytest.raises(ShapeError, match="index 5"):
        B("Selector", indices=5, in_shapes=[(2,)])


def test_selector_scalar_input():
    with pytest.raises(ShapeError, match="expected a vector"):
        B("Selector", indices=0)


@pytest.mark.parametrize("indices", [-1, [0, -2], [], "a", [0.5]])
def test_selector_rejects_bad_indices(indices):
    with pytest.raises(ValidationError):
        B("Selector", indices=indices, in_shapes=[(3,)])


def test_selector_requires_indices():
    with pytest.raises(ValidationError, match="indices"):
        B("Selector", in_shapes=[(3,)])


# -- Terminator ----------------------------------------------------------------------------------

def test_terminator():
    b = B("Terminator", in_shapes=[(3,)])
    (port,) = b.block.input_ports()
    assert port.name == "in" and port.dtype == "any"
    assert b.block.output_ports() == ()
    assert b.out_shapes == []
    assert b.output_batch([1.0, 2.0, 3.0]) == ()
    assert B("Terminator").block.infer_shapes([None]) == []


def test_terminator_takes_bool():
    b = B("Terminator")
    assert b.block.output(0.0, (np.array([True, False]),), None, None, b.p) == ()


def test_terminator_rejects_params():
    with pytest.raises(ValidationError):
        B("Terminator", gain=1.0)


def test_family():
    for kind, kw in [("Mux", {}), ("Demux", {}), ("Selector", {"indices": 0}), ("Terminator", {})]:
        cls = B(kind, kw, in_shapes=[(2,)] * (2 if kind == "Mux" else 1)).cls
        assert cls.family == "routing"
