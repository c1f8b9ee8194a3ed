"""Discrete blocks against hand-computed values: UnitDelay, ZeroOrderHold, DiscreteIntegrator,
RateLimiter, TrackHold."""
from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from blockrun.blocks.discrete import DiscreteIntegrator, RateLimiter, UnitDelay, ZeroOrderHold
from blockrun.engine import INHERIT, ShapeError
from blockrun.engine.testing import BlockUnderTest

SAMPLED = [UnitDelay, ZeroOrderHold, DiscreteIntegrator, RateLimiter]


@pytest.mark.parametrize("cls", SAMPLED)
def test_sample_time(cls):
    assert BlockUnderTest(cls).block.sample_time() == INHERIT
    assert BlockUnderTest(cls, sample_time=0.25).block.sample_time() == 0.25
    assert BlockUnderTest(cls, sample_time="1/8").block.sample_time() == 0.125


@pytest.mark.parametrize("cls", SAMPLED)
@pytest.mark.parametrize("ts", [0.0, -0.5, -2.0, True])
def test_sample_time_validation(cls, ts):
    with pytest.raises(ValidationError, match="sample_time"):
        cls.Params(sample_time=ts)


@pytest.mark.parametrize("cls", SAMPLED)
def test_batch_may_not_vary_sample_time(cls):
    with pytest.raises(ValueError, match="same for every batch instance"):
        BlockUnderTest(cls, [{"sample_time": 0.1}, {"sample_time": 0.2}])


# -- UnitDelay ------------------------------------------------------------------------------------


def test_unit_delay_scalar():
    b = BlockUnderTest(UnitDelay, initial=2.5)
    assert b.block.input_ports()[0].feedthrough is False
    assert b.state_shape is None and b.dstate_shape == ()
    assert b.initial_dstate() == 2.5
    assert b.output(7.0) == 2.5                    # out reads the state, not the input
    assert b.output(7.0, xd=-1.0) == -1.0
    assert b.update(7.0, xd=-1.0) == 7.0


def test_unit_delay_vector():
    b = BlockUnderTest(UnitDelay, in_shapes=[(3,)])
    np.testing.assert_array_equal(b.output([1.0, 2.0, 3.0]), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(b.update([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0])
    b = BlockUnderTest(UnitDelay, initial=[1.0, 2.0])   # scalar input fills the vector state
    assert b.dstate_shape == (2,) and b.block.fallback_shapes() == [(2,)]
    np.testing.assert_array_equal(b.output(5.0), [1.0, 2.0])
    np.testing.assert_array_equal(b.update(5.0), [5.0, 5.0])


def test_unit_delay_batch():
    BlockUnderTest.batch_invariant(UnitDelay, [{"initial": 0.0}, {"initial": 1.0}, {"initial": 2.0}],
                                   inputs=[[3.0], [4.0], [5.0]])
    b = BlockUnderTest(UnitDelay, [{"initial": 0.0}, {"initial": 1.0}, {"initial": 2.0}], in_shapes=[(2,)])
    np.testing.assert_array_equal(b.output_batch(np.zeros((3, 2)))[0], [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])


def test_unit_delay_shapes_and_params():
    with pytest.raises(ShapeError):
        BlockUnderTest(UnitDelay, initial=[1.0, 2.0], in_shapes=[(3,)])
    with pytest.raises(ValidationError, match="matrix"):
        UnitDelay.Params(initial=[[1.0], [2.0]])
    with pytest.raises(ValidationError):
        UnitDelay.Params(delay=2)   # unknown param


# -- ZeroOrderHold --------------------------------------------------------------------------------


def test_zoh_passes_input_at_hits():
    b = BlockUnderTest(ZeroOrderHold, sample_time=0.1)
    assert b.block.input_ports()[0].feedthrough is True
    assert b.state_shape is None and b.dstate_shape is None
    assert b.output(3.5) == 3.5
    b = BlockUnderTest(ZeroOrderHold, in_shapes=[(3,)])
    np.testing.assert_array_equal(b.output([1.0, -2.0, 3.0]), [1.0, -2.0, 3.0])


def test_zoh_output_is_a_copy():
    b = BlockUnderTest(ZeroOrderHold)
    u = np.array([4.0])
    out = b.block.output(0.0, (u,), None, None, b.p)
    u[0] = 9.0   # the upstream buffer changes after the hit; the held value must not
    assert out[0] == 4.0


def test_zoh_batch():
    BlockUnderTest.batch_invariant(ZeroOrderHold, [{"sample_time": 0.5}] * 3, inputs=[[1.0], [2.0], [3.0]])
    BlockUnderTest.batch_invariant(ZeroOrderHold, [{}] * 3, inputs=[[[1.0, 2.0]], [[3.0, 4.0]], [[5.0, 6.0]]],
                                   in_shapes=[(2,)])


# -- DiscreteIntegrator ---------------------------------------------------------------------------


def test_discrete_integrator_scalar():
    b = BlockUnderTest(DiscreteIntegrator, sample_time=0.1, gain=2.0, initial=1.0)
    assert b.block.input_ports()[0].feedthrough is False
    assert b.initial_dstate() == 1.0
    assert b.output(3.0) == 1.0
    assert b.output(3.0, xd=4.0) == 4.0
    assert b.update(3.0) == pytest.approx(1.6)          # 1 + 2 * 0.1 * 3


def test_discrete_integrator_inherits_base_step():
    b = BlockUnderTest(DiscreteIntegrator, gain=2.0, initial=1.0, dt=1e-3)
    assert b.update(3.0) == pytest.approx(1.006)        # 1 + 2 * 0.001 * 3
    b = BlockUnderTest(DiscreteIntegrator, dt=0.5)
    assert b.update(3.0, xd=1.0) == pytest.approx(2.5)


def test_discrete_integrator_vector():
    b = BlockUnderTest(DiscreteIntegrator, sample_time=0.5, gain=[1.0, 2.0])
    assert b.dstate_shape == (2,) and b.block.fallback_shapes() == [(2,)]
    np.testing.assert_allclose(b.update(5.0), [2.5, 5.0])
    b = BlockUnderTest(DiscreteIntegrator, sample_time=0.5, in_shapes=[(3,)], initial=[1.0, 2.0, 3.0])
    np.testing.assert_allclose(b.update([2.0, 0.0, -2.0]), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(b.output([2.0, 0.0, -2.0]), [1.0, 2.0, 3.0])


def test_discrete_integrator_batch():
    params = [{"sample_time": 0.1, "gain": 1.0}, {"sample_time": 0.1, "gain": 2.0},
              {"sample_time": 0.1, "gain": -1.0, "initial": 3.0}]
    BlockUnderTest.batch_invariant(DiscreteIntegrator, params, inputs=[[1.0], [2.0], [3.0]])
    b = BlockUnderTest(DiscreteIntegrator, params)
    np.testing.assert_allclose(b.update_batch(np.array([1.0, 2.0, 3.0])), [0.1, 0.4, 2.7])


def test_discrete_integrator_shapes():
    with pytest.raises(ShapeError):
        BlockUnderTest(DiscreteIntegrator, gain=[1.0, 2.0], in_shapes=[(3,)])
    with pytest.raises(ValidationError, match="matrix"):
        DiscreteIntegrator.Params(gain=[[1.0, 2.0]])


# -- RateLimiter ----------------------------------------------------------------------------------
# dt = 0.125 and rates of whole units: every limit R * Ts is a binary fraction, so the hand-computed
# values below are exact.


def test_rate_limiter_limits_each_direction_and_passes_small_changes_exactly():
    b = BlockUnderTest(RateLimiter, rising=2.0, falling=-4.0, dt=0.125)   # +0.25, -0.5 per sample
    assert b.block.input_ports()[0].feedthrough is True
    assert b.state_shape is None and b.dstate_shape == () and b.initial_dstate() == 0.0
    assert b.output(1.0) == 0.25                      # rising: at most 2 * 0.125
    assert b.output(-3.0) == -0.5                     # falling: at most 4 * 0.125
    assert b.output(0.1) == 0.1                       # inside the limits: in itself, not x + (in - x)
    assert b.output(0.05, xd=0.2) == 0.05             # where 0.2 + (0.05 - 0.2) is 0.04999999999999999
    assert b.output(1.0, xd=0.5) == 0.75
    assert b.update(1.0, xd=0.5) == 0.75              # the state is the output
    assert BlockUnderTest(RateLimiter, initial=2.0, dt=0.125).output(0.0) == 1.875   # starts from initial


def test_rate_limiter_unlimited_direction():
    b = BlockUnderTest(RateLimiter, rising=float("inf"), falling=-1.0, dt=0.125)
    assert b.output(1e6) == 1e6
    assert b.output(-1e6) == -0.125
    b = BlockUnderTest(RateLimiter, rising=0.0, falling=-float("inf"), dt=0.125)   # may only fall
    assert b.output(5.0, xd=1.0) == 1.0 and b.output(-5.0, xd=1.0) == -5.0


def test_rate_limiter_vector_and_batch():
    b = BlockUnderTest(RateLimiter, rising=[1.0, 2.0, 8.0], falling=-8.0, in_shapes=[()], dt=0.125)
    assert b.out_shapes == [(3,)]
    np.testing.assert_array_equal(b.output(0.5), [0.125, 0.25, 0.5])
    np.testing.assert_array_equal(b.output(-2.0, xd=[0.0, 0.0, 0.0]), [-1.0, -1.0, -1.0])
    BlockUnderTest.batch_invariant(RateLimiter, [{"rising": 1.0}, {"rising": 2.0, "initial": 1.0}, {"falling": -0.5}],
                                   inputs=[[3.0], [-4.0], [0.25]], xd=[0.0, 1.0, -2.0])
    BlockUnderTest.batch_invariant(RateLimiter, [{"rising": [1.0, 3.0]}] * 3,
                                   inputs=[[[1.0, 2.0]], [[-1.0, 0.0]], [[0.0, 9.0]]], in_shapes=[(2,)])


def test_rate_limiter_params():
    with pytest.raises(ValidationError, match="rising must be >= 0"):
        RateLimiter.Params(rising=-1.0)
    with pytest.raises(ValidationError, match="falling must be <= 0"):
        RateLimiter.Params(falling=[0.0, 1.0])
    with pytest.raises(ShapeError):
        BlockUnderTest(RateLimiter, rising=[1.0, 2.0], in_shapes=[(3,)])


def test_rate_limiter_turns_a_step_into_a_ramp_in_a_diagram():
    from blockrun.engine import Simulation, compile, load_text
    d = load_text("""
blockrun: 1
simulation: {t_end: 1.0, dt: 0.125, solver: rk4}
blocks:
  up:   {type: Step, time: 0.25, before: 0.0, after: 1.0}
  rl:   {type: RateLimiter, rising: 2.0, falling: -1.0, inputs: [up]}
  down: {type: Step, time: 0.5, before: 1.0, after: 0.0}
  slow: {type: RateLimiter, sample_time: 0.25, initial: 1.0, inputs: [down]}
record: {rl: rl, slow: slow}
""")
    rec = Simulation(compile(d)).run()
    # t = 0, 0.125, ..., 1: the step at 0.25 rises 0.25 per step and ends exactly on 1
    np.testing.assert_array_equal(rec["rl"], [0, 0, 0.25, 0.5, 0.75, 1, 1, 1, 1])
    # sampled every 0.25 s (held in between): falls by 1 * 0.25 per sample from t = 0.5
    np.testing.assert_array_equal(rec["slow"], [1, 1, 1, 1, 0.75, 0.75, 0.5, 0.5, 0.25])


# -- TrackHold -------------------------------------------------------------------------------------

from blockrun.blocks.discrete import TrackHold  # noqa: E402


def test_trackhold_tracks_then_holds_the_last_tracked_value():
    b = BlockUnderTest(TrackHold, initial=-1.0)
    assert b.dstate_shape == ()
    assert b.output(5.0, False) == -1.0            # nothing tracked yet: initial
    assert b.output(5.0, True) == 5.0               # tracking
    held = b.update(5.0, True)                      # step with track true stores 5
    assert held == 5.0
    assert b.output(9.0, False, xd=held) == 5.0     # released: holds
    assert b.update(9.0, False, xd=held) == 5.0
    assert b.output(7.0, True, xd=held) == 7.0


def test_trackhold_vector_with_scalar_track_and_batch():
    b = BlockUnderTest(TrackHold, in_shapes=[(2,), ()], initial=[0.5, 0.25])
    assert b.out_shapes == [(2,)]
    np.testing.assert_array_equal(b.output([1.0, 2.0], False), [0.5, 0.25])
    np.testing.assert_array_equal(b.output([1.0, 2.0], True), [1.0, 2.0])
    BlockUnderTest.batch_invariant(TrackHold, [{"initial": 0.0}, {"initial": 1.0}, {"initial": 2.0}],
                                   inputs=[[3.0, True], [4.0, False], [5.0, False]],
                                   xd=[9.0, 8.0, 7.0])


def test_trackhold_shape_errors():
    with pytest.raises(ShapeError, match="initial"):
        BlockUnderTest(TrackHold, in_shapes=[(3,), ()], initial=[1.0, 2.0])
    with pytest.raises(ShapeError):
        BlockUnderTest(TrackHold, in_shapes=[(3,), (2,)])
    with pytest.raises(ValidationError, match="matrix"):
        TrackHold.Params(initial=[[1.0]])


def test_trackhold_in_a_diagram_latches_at_release():
    from blockrun.engine import Simulation, compile, load_text
    d = load_text("""
blockrun: 1
simulation: {t_end: 1.0, dt: 0.1, solver: euler}
blocks:
  clk: {type: Clock}
  track: {type: Compare, op: "<", constant: 0.45, inputs: [clk]}
  th:  {type: TrackHold, initial: 0.0, inputs: [clk, track]}
record: {th: th}
""")
    rec = Simulation(compile(d)).run()
    # tracks t while t < 0.45, then holds the value at the last tracking step, t = 0.4
    np.testing.assert_allclose(rec["th"], [0, 0.1, 0.2, 0.3, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4])
