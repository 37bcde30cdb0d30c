"""The one stamp policy (core/stamps.py): plain pytest and hypothesis, no ROS."""
from __future__ import annotations

import math

from hypothesis import given, settings, strategies as st
import pytest

from chugo_vehicle.core.stamps import MAX_STAMP_JUMP_S, StampGuard, Verdict

A, R, D, X = Verdict.ACCEPT, Verdict.RESTART, Verdict.DROP, Verdict.INVALID


def _run(stamps, guard=None):
    guard = guard or StampGuard()
    return [guard.check(t) for t in stamps]


def _steady(t0, n, dt=0.01):
    return [t0 + dt * k for k in range(n)]


@pytest.mark.parametrize('bad', [0.0, -1.0, math.nan, math.inf, -math.inf])
def test_zero_negative_non_finite_are_invalid_and_never_latch(bad):
    stamps = _steady(100.0, 5) + [bad] + _steady(100.05, 5)
    assert _run(stamps) == [A] * 5 + [X] + [A] * 5


def test_single_jump_ahead_is_dropped_and_later_samples_go_on():
    for jump in (3.0, 1000.0):
        stamps = _steady(100.0, 5) + [100.04 + jump] + _steady(100.05, 5)
        assert _run(stamps) == [A] * 5 + [D] + [A] * 5


def test_jump_ahead_that_persists_is_a_restart_after_three_samples():
    # A 6 s outage of the stream, then samples again.
    stamps = _steady(100.0, 5) + _steady(106.0, 5)
    assert _run(stamps) == [A] * 5 + [D, D, R, A, A]


def test_jump_back_is_a_restart_at_once():
    assert _run(_steady(100.0, 3) + _steady(0.01, 3)) == [A] * 3 + [R, A, A]


def test_small_step_back_is_dropped_then_resynchronised():
    # One sample 0.9 s ahead was accepted; the true timeline continues 0.9 s behind it.
    stamps = _steady(100.0, 3) + [100.92] + _steady(100.03, 4)
    assert _run(stamps) == [A] * 3 + [A] + [D, D, R, A]


def test_duplicates_are_dropped_and_never_confirm():
    assert _run([100.0, 100.01, 100.01, 100.01, 100.01, 100.02]) == [A, A, D, D, D, A]


def test_reset_accepts_any_next_valid_stamp():
    guard = StampGuard()
    _run(_steady(100.0, 3), guard)
    guard.reset()
    assert guard.check(5000.0) is A


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError):
        StampGuard(confirm=1)


@settings(max_examples=200, deadline=None)
@given(t0=st.floats(0.001, 1e6), n=st.integers(1, 50),
       dt=st.floats(1e-4, 0.999 * MAX_STAMP_JUMP_S))
def test_a_steady_stream_is_always_accepted(t0, n, dt):
    assert _run(_steady(t0, n, dt)) == [A] * n


@settings(max_examples=200, deadline=None)
@given(prefix=st.lists(st.one_of(st.floats(-1e9, 1e9),
                                 st.sampled_from([0.0, math.nan, math.inf, -math.inf])),
                       max_size=30),
       t0=st.floats(0.001, 1e6))
def test_any_garbage_is_recovered_from_within_three_steady_samples(prefix, t0):
    guard = StampGuard()
    _run(prefix, guard)
    verdicts = _run(_steady(t0, 6), guard)
    # Within three samples the steady stream is in (accepted or restarted onto), then
    # every sample is accepted.
    first = next(i for i, v in enumerate(verdicts) if v in (A, R))
    assert first <= 2
    assert verdicts[first + 1:] == [A] * (5 - first)


@settings(max_examples=200, deadline=None)
@given(stamps=st.lists(st.one_of(st.floats(-10.0, 1e4), st.just(math.nan)), max_size=60))
def test_accepted_stamps_only_increase_between_restarts(stamps):
    guard = StampGuard()
    last = None
    for t in stamps:
        v = guard.check(t)
        if v is R:
            last = t
        elif v is A:
            assert last is None or t > last
            last = t
        assert v not in (A, R) or (math.isfinite(t) and t > 0.0)
