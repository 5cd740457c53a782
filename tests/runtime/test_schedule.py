"""Which commands a plant step applies (piperack.runtime.schedule)."""
from __future__ import annotations

import pytest

from piperack.runtime.schedule import command_stamp_ns, command_step

PERIOD = 10_000_000


def test_no_delay_applies_the_answer_to_the_same_step():
    assert [command_step(k, 0) for k in range(4)] == [0, 1, 2, 3]


def test_one_period_delay_applies_the_previous_answer_and_the_first_twice():
    assert [command_step(k, 1) for k in range(4)] == [0, 0, 1, 2]
    assert command_stamp_ns(5, 1, PERIOD) == 4 * PERIOD


def test_other_delays_are_refused():
    with pytest.raises(ValueError, match='command_delay_periods'):
        command_step(3, 2)


def test_the_realtime_verdict_turns_behind_and_back_with_hysteresis():
    from piperack.runtime.schedule import DeadlineMonitor
    mon = DeadlineMonitor(window=100)
    changes = [mon.record(k < 10) for k in range(100)]          # 10 of 100 missed
    assert mon.behind and sum(changes) == 1
    for _ in range(9):
        mon.record(False)
    assert mon.behind and mon.ratio == 0.01                      # 1 % left: not yet below it
    assert mon.record(False) and not mon.behind and mon.ratio == 0.0
    quiet = DeadlineMonitor(window=100)
    assert not any(quiet.record(k == 150) for k in range(300))   # 1 miss in the window: never behind
