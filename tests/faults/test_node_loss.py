"""Node loss: kill -9 of one node mid-run.  The remaining nodes go to their safe behaviour (the plant's
wheel hold / arm hold within 5 control periods, on /diagnostics), the launcher ends the run naming the
dead node, every other node is stopped, and the data up to the kill is kept (series.npz, the bag)."""
from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from piperack.interface import RunParams

from fault_helpers import LiveRun, alive, periods_to_safe_state, steps
from system_helpers import scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
CASE1 = scenario('case1_stabilization.yaml')
GROUP = 'node loss'
SAFE_WITHIN = 5  # control periods


def _kill_mid_run(tmp_path, slot: int, victim: str, at: float, *args: str, scenario_path=CASE1):
    live = LiveRun.start(scenario_path, tmp_path / 'run', slot, *args)
    live.wait_sim_time(at)
    pids = live.pids()
    live.kill(victim)
    run = live.finish()
    return run, pids


def _ended_naming(run, pids, victim: str) -> tuple[bool, str]:
    named = f'node "{victim}" died (killed by SIGKILL)' in run.stderr
    survivors = [n for n, pid in pids.items() if n != victim and alive(pid)]
    ok = run.returncode == 1 and named and not survivors and victim in (run.summary.get('error') or '')
    return ok, (f'exit {run.returncode}, reason names {victim}: {named}, nodes left running: '
                f'{survivors or "none"}')


@pytest.mark.exclusive  # realtime: a parallel test's load would change what is measured
@pytest.mark.parametrize('victim, slot, topic, input_', [
    ('mpc_node', 0, 'mpc', 'wheel'),
    ('arm_controller_node', 1, 'arm', 'arm'),
])
def test_controller_loss_realtime(tmp_path, reliability, victim, slot, topic, input_):
    """Realtime mode (sim time keeps going): the plant serves the last command for one period, then its
    safe default; in lockstep the plant would stop stepping instead (tests/system/test_launcher.py)."""
    run, pids = _kill_mid_run(tmp_path, slot, victim, 0.5, '--duration', '3', '--mode', 'realtime')
    ended, how = _ended_naming(run, pids, victim)
    series = run.series
    truth = series['truth']
    last_k = int(steps(series[topic]['t'])[-1])
    periods = periods_to_safe_state(truth, last_k)
    after = steps(truth['t']) > last_k + 1
    diag = f'[plant_node] WARN: no fresh command: safe default for {input_}' in run.stdout
    applied = np.abs(np.concatenate([truth['tau_w1_applied'][after], truth['tau_w2_applied'][after]]))
    within_limit = bool(applied.size) and float(applied.max()) <= 1.0
    ok = ended and periods is not None and periods <= SAFE_WITHIN and diag and within_limit
    k_truth = steps(truth['t'])
    drift = {k: float(np.max(np.abs(truth[k][k_truth > last_k] - truth[k][k_truth == last_k + 1][0])))
             for k in ('theta', 'ee_x', 'ee_y', 'ee_z')} if after.any() else {}
    hold = 'wheel hold (PD brake)' if input_ == 'wheel' else 'arm hold (tau = h(q, dq))'
    reliability(GROUP, f'kill -9 {victim} at sim {last_k * 0.01:.2f} s (realtime, Case 1)',
                f'plant: last command 1 period, then {hold}, WARN on /diagnostics; run ends naming the node',
                f'{how}; plant WARN "safe default for {input_}": {diag}; {int(after.sum())} steps taken after '
                f'the kill, |tau_w applied| <= {applied.max() if applied.size else float("nan"):.3f} N m, theta moved '
                f'{drift.get("theta", float("nan")):.2e} rad, E-E moved '
                f'{1e3 * max(drift.get(k, float("nan")) for k in ("ee_x", "ee_y", "ee_z")):.2f} mm in them',
                f'{periods} period(s)' if periods is not None else 'never', 'none (series.npz to the stop)', ok)
    assert ok, run.stdout + run.stderr


def test_planner_loss_after_the_plan_is_latched(tmp_path, reliability):
    run, pids = _kill_mid_run(tmp_path, 2, 'planner_node', 0.3, '--duration', '3',
                              scenario_path=scenario('case2_nominal.yaml'))
    ended, how = _ended_naming(run, pids, 'planner_node')
    s, series = run.summary, run.series
    # Every step up to the stop: the launcher stops the nodes at once when one dies, so the answers to the
    # last state or two (published just before) may still be in flight.
    answered = len(series['arm']['t']) >= len(series['truth']['t']) - 2
    degraded = s['watchdog_holds'] + s['lockstep_timeouts']
    ok = ended and answered and degraded == 0 and not s['fell']
    reliability(GROUP, f'kill -9 planner_node after the plan is latched (sim {series["truth"]["t"][-1]:.2f} s at '
                'the stop, Case 2 nominal)',
                'the arm controller keeps its latched plan and answers every step; run ends naming the node',
                f'{how}; arm answered {len(series["arm"]["t"])} of {len(series["truth"]["t"])} steps; '
                f'watchdog holds + lockstep timeouts: {degraded}',
                '0 periods (no degradation)', 'none', ok)
    assert ok, run.stdout + run.stderr


def test_recorder_loss_keeps_a_readable_bag(tmp_path, reliability):
    from piperack.bag.analyze import read_bag
    run, pids = _kill_mid_run(tmp_path, 3, 'recorder_node', 1.0, '--duration', '4', '--bag-dir',
                              str(tmp_path / 'bags'))
    ended, how = _ended_naming(run, pids, 'recorder_node')
    (bag,) = (tmp_path / 'bags').iterdir()
    data = read_bag(bag)
    recorded = data.series['/plant/truth']
    truth = run.series['truth']
    n = len(recorded['t'])
    same = n > 0 and all(np.array_equal(recorded[k], truth[k][:n]) for k in ('t', 'theta', 'tau_w1_applied'))
    lost_s = float(truth['t'][-1] - recorded['t'][-1]) if n else float('inf')
    ok = ended and same and lost_s < 1.0
    reliability(GROUP, 'kill -9 recorder_node mid-run (--bag-dir, Case 1)',
                'the control loop is unaffected; run ends naming the node; the bag up to the last checkpoint '
                'is readable (< 1 s lost, docs/BAGS.md)',
                f'{how}; bag readable, {n} /plant/truth samples identical to the run\'s series: {same}',
                '0 periods (the recorder is not in the loop)',
                f'{lost_s:.2f} s of sim time (bag end to the run\'s stop, an upper bound)', ok)
    assert ok, run.stdout + run.stderr


def test_bridge_loss(tmp_path, reliability):
    run, pids = _kill_mid_run(tmp_path, 4, 'zenoh_bridge_node', 0.6, '--duration', '3', '--bridge',
                              '--set', 'zenoh_bridge_node.bridge.listen=[tcp/127.0.0.1:17491]')
    ended, how = _ended_naming(run, pids, 'zenoh_bridge_node')
    s, series = run.summary, run.series
    degraded = s['watchdog_holds'] + s['lockstep_timeouts']
    # Cut mid-run: the plant's truth of t_(k+1) needed the answers up to t_(k-d) only (d periods of
    # command delay), so at the stop the answers' series may trail the truth by d + 1 samples, and by no
    # more: the launcher reads its record once every node has stopped, nothing of it still in flight.
    lag = 1 + RunParams(duration=3.0).command_delay_periods   # the run above: Case 1, default schedule
    answered = min(len(series['mpc']['t']), len(series['arm']['t'])) >= len(series['truth']['t']) - lag
    ok = ended and degraded == 0 and answered
    reliability(GROUP, 'kill -9 zenoh_bridge_node mid-run (--bridge, Case 1)',
                'the ROS side never stalls (the bridge is not in the loop); run ends naming the node',
                f'{how}; controllers answered every step ({len(series["truth"]["t"])} truth samples), '
                f'watchdog holds + lockstep timeouts: {degraded}',
                '0 periods (no degradation)', 'none (series.npz to the stop)', ok)
    assert ok, run.stdout + run.stderr


def test_launcher_loss_stops_every_node_and_closes_the_bag(tmp_path, reliability):
    """kill -9 of the launcher itself: no one is left to stop the nodes, so each asked the kernel to be
    sent SIGTERM when its launcher exits (piperack.runtime.parent), and the recorder closes its bag."""
    from piperack.bag.analyze import read_bag
    live = LiveRun.start(CASE1, tmp_path / 'run', 5, '--duration', '10', '--bag-dir', str(tmp_path / 'bags'))
    live.wait_sim_time(1.0)
    pids = live.pids()
    live.proc.kill()
    live.proc.communicate(timeout=60)
    deadline = time.monotonic() + 60.0   # a hang guard, not a measurement
    while (left := [n for n, pid in pids.items() if alive(pid)]) and time.monotonic() < deadline:
        time.sleep(0.1)
    for name in left:   # failed: leave no orphan to disturb the tests that follow
        os.kill(pids[name], signal.SIGKILL)
    (bag,) = (tmp_path / 'bags').iterdir()
    data = read_bag(bag)
    n = len(data.series['/plant/truth']['t'])
    closed = data.custom.get('messages_lost') == '0'   # written by the recorder's close only
    ok = not left and closed and n >= 100
    reliability(GROUP, 'kill -9 the launcher mid-run (--bag-dir, Case 1)',
                'every node stops by itself (SIGTERM at its launcher\'s exit); the recorder closes its bag',
                f'nodes left running: {left or "none"}; bag closed with 0 messages lost: {closed}, '
                f'{n} /plant/truth samples',
                'n/a (the run ends)', 'none: the bag holds every step up to the stop', ok)
    assert ok, f'left {left}, bag closed {closed} ({data.custom}), {n} truth samples'
