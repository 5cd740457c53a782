"""The sim-time watchdog of the controllers (piperack.runtime.watchdog)."""
from __future__ import annotations

from piperack.runtime.pairing import StampedInputs
from piperack.runtime.watchdog import Freshness, held_period_answered

PERIOD = 10_000_000


def test_freshness_is_stale_before_any_data_and_after_the_allowed_periods():
    f = Freshness(PERIOD, 5)
    assert f.stale(0)
    f.update(3 * PERIOD)
    assert not f.stale(8 * PERIOD)        # 5 periods old: still fresh
    assert f.stale(8 * PERIOD + 1)        # older than 5 periods
    f.update(2 * PERIOD)                  # an older stamp never rejuvenates
    assert f.last_ns == 3 * PERIOD
    assert f.age_periods(13 * PERIOD) == 10.0


def test_a_hold_is_due_only_after_a_valid_state_went_stale_and_once_per_time():
    f = Freshness(PERIOD, 5)
    assert not f.needs_hold(100 * PERIOD, answered_ns=-1)     # never had a state: the plant covers the start
    f.update(10 * PERIOD)
    assert not f.needs_hold(15 * PERIOD, answered_ns=10 * PERIOD)
    assert f.needs_hold(16 * PERIOD, answered_ns=10 * PERIOD)
    assert not f.needs_hold(16 * PERIOD, answered_ns=16 * PERIOD)  # already answered at this time


def test_after_a_hold_the_state_of_the_held_period_is_still_answered_and_older_ones_never():
    """The plant publishes /clock(t_k) before the state of t_k: a hold on that tick must leave the state
    of t_k due (else every later period would be answered by its hold first, for good)."""
    inputs = StampedInputs(('joints', 'odom'))
    answered = held_period_answered(16 * PERIOD, PERIOD)
    for stamp in (15 * PERIOD, 16 * PERIOD):   # a late state of the period before, and the held period's
        inputs.put('joints', stamp, stamp)
        inputs.put('odom', stamp, stamp)
    assert inputs.due(answered, oldest_first=True) == 16 * PERIOD
    assert inputs.due(16 * PERIOD, oldest_first=True) is None   # what counting t_k as answered did
