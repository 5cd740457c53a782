"""A plant stalled in a realtime run (SIGSTOP for STALL_S): a managed overrun moves the schedule on from
the late step; the anchored schedule (``run.realtime.manage_overruns: false``) runs the following
periods late until they have made the stall up (docs/SYSTEM.md, "Overruns").

Both checks follow from the schedule's arithmetic, whatever the machine's speed: the period in which the
plant was stopped ends at least STALL_S - Ts late; managed, that is slip; anchored, each later period's
deadline is only Ts after the one before, so at least (STALL_S - Ts) / Ts periods in a row end late.
"""
from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from fault_helpers import CONTROL_PERIOD_S, LiveRun
from system_helpers import scenario

# exclusive: a realtime run at real-time priority; the parallel session's load is no part of it.
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive]
CASE1 = scenario('case1_stabilization.yaml')
STALL_S = 0.5


def stalled_run(run_dir, *args: str):
    live = LiveRun.start(CASE1, run_dir, 3, '--duration', '4', '--mode', 'realtime', *args)
    live.wait_sim_time(1.0)
    plant = live.pids()['plant_node']
    os.kill(plant, signal.SIGSTOP)
    try:
        time.sleep(STALL_S)   # the injected stall, not a measurement
    finally:
        os.kill(plant, signal.SIGCONT)
    return live.finish()


def longest_late_streak(late_ms: np.ndarray) -> int:
    late = np.nan_to_num(late_ms, nan=0.0) > 0.0
    streak = best = 0
    for flag in late:
        streak = streak + 1 if flag else 0
        best = max(best, streak)
    return best


def test_a_managed_overrun_moves_the_schedule_on_by_the_stall(tmp_path):
    result = stalled_run(tmp_path / 'run')
    assert result.returncode == 0, result.stdout + result.stderr
    s, truth = result.summary, result.series['truth']
    assert s['schedule_slip_s'] >= STALL_S - CONTROL_PERIOD_S, s
    slip = truth['schedule_slip_ms']
    assert np.all(np.diff(slip) >= 0.0) and s['schedule_slip_s'] == pytest.approx(1e-3 * slip[-1])
    assert 'behind wall time' in s['realtime_verdict']   # 0.5 s of 4 s: real time not kept, and said


def test_the_anchored_schedule_runs_late_until_the_stall_is_made_up(tmp_path):
    result = stalled_run(tmp_path / 'run', '--set', 'run.realtime.manage_overruns=false')
    assert result.returncode == 0, result.stdout + result.stderr
    s, truth = result.summary, result.series['truth']
    assert s['schedule_slip_s'] == 0.0
    assert longest_late_streak(truth['period_late_ms']) >= int((STALL_S - CONTROL_PERIOD_S) / CONTROL_PERIOD_S)
    assert s['deadline_misses'] >= int((STALL_S - CONTROL_PERIOD_S) / CONTROL_PERIOD_S)
