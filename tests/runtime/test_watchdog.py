"""The sim-time watchdog of the controllers (piperack.runtime.watchdog)."""
from __future__ import annotations

from piperack.runtime.watchdog import Freshness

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
