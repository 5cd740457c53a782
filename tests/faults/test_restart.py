"""Node loss with restart: `piperack run --restart mpc_node --restart arm_controller_node`, lockstep
Case 1; kill -9 of the MPC at sim 0.8 s, then of the arm controller at sim 3.0 s.  Each is started
again by the launcher (said on its output, listed in summary.json ``restarts``, its log so far rotated);
the plant waits for the missing command (lockstep timeout, reported), then serves it by its watchdog
(last command one period, then the safe default) until the restarted node answers; control resumes
without a fall.

Timing: a restarted node needs wall time (a new process: imports, the model, then DDS discovery, where
a participant that joins late hears of the others at their next periodic announcement, up to 3 s).
The run must outlast it: after the plant's 2 s lockstep wait it steps on in degraded lockstep (one
control period of wall per step for the missing command, plus the physics, so at most as fast as real
time).  The kills come at the first progress line (every 0.6 s of sim time) at or after 0.8 s and 3.0 s:
1.8 s of sim time from the MPC's kill to the arm's, 3 s from the arm's to the end, so at least 3.8 and
5 s of wall, more on a slower (loaded) machine, whose restarts are slower too."""
from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest

from fault_helpers import LiveRun, alive, hold_steps, steps
from system_helpers import scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
VICTIMS = (('mpc_node', 'mpc', 0.8), ('arm_controller_node', 'arm', 3.0))
DURATION_S = 6.0
LOG_TIME = re.compile(r'^\[\w+\] \[(\d+\.\d+)\]')


def _first_log_time(log: Path) -> float | None:
    """Wall time (epoch) of the first rclpy log line of a node's log: the node is up."""
    for line in log.read_text(errors='replace').splitlines():
        m = LOG_TIME.match(line)
        if m:
            return float(m.group(1))
    return None


def test_killed_controllers_are_restarted_and_control_resumes(tmp_path, reliability):
    live = LiveRun.start(scenario('case1_stabilization.yaml'), tmp_path / 'run', 8, '--duration', str(DURATION_S),
                         '--restart', 'mpc_node', '--restart', 'arm_controller_node')
    killed = {}
    for victim, _, at in VICTIMS:
        live.wait_sim_time(at)
        pid = live.pids()[victim]
        live.kill(victim)
        killed[victim] = (pid, time.time())
    run = live.finish(timeout=120)
    s, series = run.summary, run.series
    truth = series['truth']
    restarts = {e['node']: e for e in s.get('restarts', [])}
    survivors = [n for n, entry in run.nodes.items() if alive(entry['pid'])]
    base = run.returncode == 0 and not s['fell'] and len(s.get('restarts', [])) == 2 and not survivors
    k_truth = steps(truth['t'])
    held = hold_steps(truth)
    all_ok = base
    for victim, key, _ in VICTIMS:
        event = restarts.get(victim, {})
        said = f'node "{victim}" died (killed by SIGKILL) at sim time ' in run.stdout and 'restarted' in run.stdout
        kill_k = int(round(event.get('sim_time_s', 0.0) / 0.01))
        k = steps(series[key]['t'])
        last_old = int(k[k <= kill_k].max()) if np.any(k <= kill_k) else None
        # The plant's safe-default steps caused by this loss: the contiguous run of holds after the kill,
        # before the next victim's; the plant's commands are fresh again after it (or at once, if the node
        # was back within the plant's lockstep wait).
        later = [restarts.get(v, {}).get('sim_time_s') for v, _, _ in VICTIMS if v != victim]
        bound = min([round(t / 0.01) for t in later if t is not None and t > event.get('sim_time_s', 0.0)],
                    default=int(k_truth[-1]) + 1)
        window = []
        for h in held[(held > (last_old or 0)) & (held < bound)].tolist():
            if window and h != window[-1] + 1:
                break
            window.append(h)
        answered = k[k > (last_old or 0)]
        resumed_k = window[-1] + 1 if window else (int(answered[0]) if answered.size else int(k_truth[-1]) + 1)
        resumed = resumed_k + 5 <= int(k_truth[-1]) and not np.any((held >= resumed_k) & (held < resumed_k + 5))
        lost = int(np.sum(k_truth > (last_old or 0))) - int(np.sum(k > (last_old or 0)))
        new_log = Path(run.nodes[victim]['log'])
        rotated = Path(event.get('old_log', '')).is_file() and new_log.is_file()
        up = _first_log_time(new_log)
        up_s = up - killed[victim][1] if up is not None else float('nan')
        theta_after = np.abs(truth['theta'][k_truth >= (last_old or 0)])
        ok = base and said and resumed and rotated and event.get('pid') != killed[victim][0]
        all_ok = all_ok and ok
        to_safe = f'{window[0] - last_old} period(s) to the safe default' if window and last_old is not None \
            else '0 periods (back within the plant\'s lockstep wait: no step without its command)'
        reliability('node loss', f'kill -9 {victim} at sim {event.get("sim_time_s", float("nan")):.2f} s with '
                    f'--restart {victim} (lockstep, Case 1)',
                    'the launcher restarts it (same parameters and ROS domain, log rotated), says so and lists it in '
                    'summary.json; the plant waits (lockstep timeout), then holds; control resumes without a fall',
                    f'exit {run.returncode}, restart said: {said}, summary restarts: {len(s.get("restarts", []))} '
                    f'(this node: {victim in restarts}), old log kept: {rotated}; node up (first log line) '
                    f'{up_s:.1f} s of wall after the kill; the plant\'s commands fresh again '
                    f'{resumed_k - (last_old or 0)} periods of sim time after its last answer ({len(window)} steps '
                    f'under the plant\'s safe default); |theta| after the kill <= {float(theta_after.max()):.4f} rad, '
                    f'fell: {s["fell"]}; lockstep timeouts in the run {s["lockstep_timeouts"]}',
                    to_safe,
                    f'{lost} steps of /{key}/status missing from the run\'s record (the node down, then the '
                    'launcher\'s reader matched the new publisher late); none of the plant\'s truth', ok)
    assert all_ok, run.stdout + run.stderr


def test_restart_of_a_node_that_cannot_continue_the_run_is_refused(tmp_path, reliability):
    from fault_helpers import run
    result = run(scenario('case1_stabilization.yaml'), tmp_path / 'run', 8, '--restart', 'plant_node')
    said = '--restart plant_node: only mpc_node, arm_controller_node, planner_node, zenoh_bridge_node' in result.stderr
    ok = result.returncode == 2 and said and not (tmp_path / 'run').exists()
    reliability('bad configuration', '--restart plant_node (the plant owns sim time)',
                'clear error naming the option, exit status 2, nothing started',
                f'exit {result.returncode}; "--restart plant_node: only mpc_node, ... can be restarted": {said}; '
                f'run directory created: {(tmp_path / "run").exists()}', 'n/a (refused before start)', 'n/a', ok)
    assert ok, result.stdout + result.stderr
