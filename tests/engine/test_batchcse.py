"""Common subexpressions of batch code (engine/plan/batchcse.py): a value computed again is
read from the name that holds it, and only while that name still holds it."""
from __future__ import annotations

import numpy as np

from blockrun.engine.plan.batchcse import Reuse


def rewrite(lines: list[str], nested: set[int] = frozenset()) -> list[str]:
    reuse = Reuse()
    return [reuse.line("    " + line, nested=i in nested).strip() for i, line in enumerate(lines)]


def test_a_repeated_pure_expression_reads_the_name_that_holds_it():
    out = rewrite(["a = np.cos(x) * k", "b = np.cos(x) * k + 1.0", "c = np.cos(x)"])
    assert out == ["a = np.cos(x) * k", "b = a + 1.0", "c = np.cos(x)"]


def test_a_subexpression_inside_a_larger_one_is_reused():
    out = rewrite(["c = np.cos(phi)", "f = m * (g / (np.cos(phi) * np.cos(theta)))"])
    assert out[1] == "f = m * (g / (c * np.cos(theta)))"


def test_a_copy_carries_the_value_and_the_same_operation_on_it_is_reused():
    out = rewrite(["a = x", "b = a * 2.0", "c = x * 2.0"])
    assert out == ["a = x", "b = a * 2.0", "c = b"]


def test_a_reassigned_name_no_longer_stands_for_the_old_value():
    out = rewrite(["a = x + y", "a = z", "b = x + y"])
    assert out[2] == "b = x + y"


def test_the_inputs_changing_makes_the_expression_new():
    out = rewrite(["a = x + y", "x = w", "b = x + y"])
    assert out[2] == "b = x + y"


def test_a_store_into_a_state_list_makes_its_reads_new():
    out = rewrite(["a = X[0] * 2.0", "XD[0] = a", "b = XD[0] * 2.0", "XD[0] = q", "c = XD[0] * 2.0"])
    assert out[2] == "b = XD[0] * 2.0" and out[4] == "c = XD[0] * 2.0"
    assert rewrite(["a = X[1] + 1.0", "b = X[1] + 1.0"])[1] == "b = a"


def test_lines_inside_a_branch_reuse_nothing_and_their_names_hold_new_values():
    out = rewrite(["a = x * 3.0", "a = x * 3.0", "b = x * 3.0"], nested={1})
    assert out == ["a = x * 3.0", "a = x * 3.0", "b = x * 3.0"]


def test_impure_or_unknown_calls_are_never_reused():
    out = rewrite(["a = rng(x)", "b = rng(x)", "c = np.random.normal(x)", "d = np.random.normal(x)"])
    assert out == ["a = rng(x)", "b = rng(x)", "c = np.random.normal(x)", "d = np.random.normal(x)"]


def test_the_rewritten_code_computes_the_same_arrays_bit_for_bit():
    rng = np.random.default_rng(3)
    env = {"np": np, "x": rng.normal(size=64), "y": rng.normal(size=64), "k": 1.7}
    lines = ["a = np.sin(x) * k + y", "b = (np.sin(x) * k + y) / (1.0 + np.cos(y))",
             "c = np.where(x > 0.0, np.sin(x) * k, -(np.sin(x) * k))", "d = np.sqrt(np.abs(np.sin(x) * k + y))"]
    plain, reused = dict(env), dict(env)
    exec("\n".join(lines), plain)
    rewritten = rewrite(lines)
    assert rewritten != lines
    exec("\n".join(rewritten), reused)
    for name in "abcd":
        np.testing.assert_array_equal(reused[name], plain[name])


def test_a_deep_chain_of_shared_values_keeps_small_keys():
    """Each value is numbered, not expanded into the tree it stands for: 300 doublings (a tree
    of 2**300 leaves if expanded) are rewritten at once."""
    lines = ["v0 = x + 1.0"] + [f"v{i} = v{i - 1} + v{i - 1}" for i in range(1, 300)] + ["w = v298 + v298"]
    out = rewrite(lines)
    assert out[-1] == "w = v299"
