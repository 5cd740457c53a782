"""Which commands a plant step applies (piperack.runtime.schedule)."""
from __future__ import annotations

import pytest

from piperack.runtime.schedule import WallClockSchedule, command_stamp_ns, command_step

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


def _lateness(schedule: WallClockSchedule, work: list[float]) -> list[float]:
    """How late each period ends, for a plant whose step k takes ``work[k]`` seconds and which sleeps
    to the deadline when it is early (as plant_node does)."""
    now, out = schedule.anchor, []
    for k, w in enumerate(work):
        now = max(now + w, schedule.due(k))
        out.append(schedule.overrun(k, now))
    return out


def test_a_managed_overrun_moves_the_schedule_on_from_the_late_end():
    s = WallClockSchedule(anchor=0.0, period=0.01)
    assert s.due(0) == pytest.approx(0.01)
    assert s.overrun(0, 0.009) == 0.0 and s.slip == 0.0          # on time: nothing moves
    assert s.overrun(1, 0.035) == pytest.approx(0.015)           # period 1 was due at 0.02
    assert s.due(2) == pytest.approx(0.045) and s.slip == pytest.approx(0.015)   # a whole period after the late end


def test_one_stall_is_one_late_period_managed_and_a_run_of_late_periods_unmanaged():
    stall = [0.004, 0.05] + [0.008] * 30      # one 50 ms stall, then 8 ms of work per 10 ms period
    managed = WallClockSchedule(anchor=0.0, period=0.01)
    anchored = WallClockSchedule(anchor=0.0, period=0.01, manage_overruns=False)
    late = _lateness(managed, stall)
    assert sum(x > 0.0 for x in late) == 1 and late[1] == pytest.approx(0.04)
    assert managed.slip == pytest.approx(0.04)
    late = _lateness(anchored, stall)
    # 40 ms behind, made up at 2 ms of slack per period: 20 late periods, each starting late.
    assert sum(x > 1e-12 for x in late) == 20 and late[2] == pytest.approx(0.038)
    assert anchored.slip == 0.0 and anchored.anchor == 0.0
