"""Bad messages on every command topic, injected by a separate rclpy process into a running lockstep
Case-1 graph: NaN/Inf, wrong lengths, wrong or duplicate joint names, a wrong frame, and absurd
magnitudes (1e9 N m, well-formed), and foreign commands (well-formed, within the limits, stamped with
the current step, from another publisher).  The policy (plant_node, docs/SYSTEM.md, docs/INTERFACES.md):
every one rejected with a WARN naming topic and reason, counted, never applied; the step keeps the
valid command of its stamp, so the run's truth is bit-identical to an undisturbed run.  The injector
paces itself by sim time, so every injection lands inside the run however fast the run goes."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from piperack.interface import RunParams
from piperack.runtime.schedule import command_step

from fault_helpers import LiveRun, domain, steps
from system_helpers import ROOT, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
GROUP = 'bad messages'
INJECTOR = Path(__file__).with_name('inject_commands.py')
DURATION_S = 3.0  # sim time: the injector sends until 0.5 s before the end, paced by /clock
KINDS = ('malformed', 'absurd', 'foreign')  # all in one run: each message is rejected on its own
PHYSICAL = ('t', 'theta', 'theta_dot', 'roll', 'tau_w1_applied', 'tau_w2_applied', 'ee_x', 'ee_y', 'ee_z')


def _injector(domain_id: int, kinds: str, out: Path) -> subprocess.Popen:
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id)}
    env.pop('ROS_LOCALHOST_ONLY', None)
    return subprocess.Popen([sys.executable, str(INJECTOR), kinds, str(out), str(DURATION_S)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _inject(tmp_path, slot: int, kinds: str):
    """The injector is started first, in the domain the run will take: its start-up (imports, the robot
    model) is over before sim time starts, so it sends from the first steps however fast the run goes."""
    out = tmp_path / 'injected.json'
    injector = _injector(domain(slot), kinds, out)
    live = LiveRun.start(scenario('case1_stabilization.yaml'), tmp_path / 'run', slot, '--duration', str(DURATION_S))
    if live.domain != domain(slot):  # that domain was in use: the run took another one
        injector.kill()
        injector.communicate()
        injector = _injector(live.domain, kinds, out)
    run = live.finish()
    log, _ = injector.communicate(timeout=90)
    assert injector.returncode == 0, log
    return run, json.loads(out.read_text())


def _only_genuine_wheel_commands(run) -> bool:
    """Every wheel torque the plant applied is the MPC's answer to the state that step applies (the
    schedule's: one period before it by default), clipped to the limit."""
    truth, mpc = run.series['truth'], run.series['mpc']
    delay = RunParams(duration=1.0).command_delay_periods
    answer = {int(k): (u1, u2) for k, u1, u2 in zip(steps(mpc['t']), mpc['u_tau1'], mpc['u_tau2'])}
    for k, a1, a2 in zip(steps(truth['t'][1:]) - 1, truth['tau_w1_applied'][1:], truth['tau_w2_applied'][1:]):
        j = command_step(int(k), delay)
        if j not in answer or not np.allclose((a1, a2), np.clip(answer[j], -1.0, 1.0), rtol=0.0, atol=1e-12):
            return False
    return True


def _said(stdout: str, reader: str, topic: str, reason: str) -> bool:
    return any(line.startswith(f'[{reader}] WARN: rejected {topic}: ') and reason in line
               for line in stdout.splitlines())


def test_bad_commands_are_rejected_never_applied(tmp_path, reliability, clean_case1):
    run, injected = _inject(tmp_path, 6, ','.join(KINDS))
    sent, s = injected['sent'], run.summary
    truth, clean = run.series['truth'], clean_case1.series['truth']
    n = min(len(truth['t']), len(clean['t']))  # the steps of both runs: this run's, from the longer reference
    identical = all(np.array_equal(truth[k][:n], clean[k][:n]) for k in PHYSICAL)
    genuine = _only_genuine_wheel_commands(run) and all(np.all(np.isfinite(truth[k])) for k in PHYSICAL)
    in_run = injected['sent_until_ns'] is not None and injected['sent_until_ns'] <= 1e9 * (DURATION_S - 0.5)
    to_plant = sum(n for t in ('/rover/wheel_torques', '/arm/joint_torques') for _, _, _, n, _ in sent[t])
    degraded = s['watchdog_holds'] + s['lockstep_timeouts']
    base = (run.returncode == 0 and in_run and identical and genuine and degraded == 0 and not s['fell']
            and 0 < s['commands_rejected'] <= to_plant)
    all_ok = base
    for topic, messages in sent.items():
        reader = 'arm_controller_node' if topic == '/mpc/stabilizing_force' else 'plant_node'
        for kind, label, reason, sends, seen in messages:
            diag = seen and _said(run.stdout, reader, topic, reason)
            all_ok = all_ok and diag
            foreign = kind == 'foreign'
            reliability(GROUP, f'{topic}: {label} (stamped with the current step' +
                        (', in the limits, from a foreign publisher)' if foreign else ')'),
                        ('does not replace the genuine command: rejected (publication sequence not the expected '
                         'node\'s stream) with a WARN, never applied' if foreign else
                         'rejected with a WARN naming topic and reason, never applied (no jump in the truth)'),
                        f'{reader} WARN "rejected {topic}: ... {reason} ...": {diag} (sent {sends}x' +
                        (')' if foreign else ' until seen)') + f'; every applied wheel torque the MPC\'s own: '
                        f'{genuine}; truth bit-identical to the undisturbed run: {identical}',
                        f'0 periods (never applied; {degraded} watchdog holds / lockstep timeouts)', 'none',
                        base and diag)
    print(f'plant rejected {s["commands_rejected"]} of the {to_plant} commands sent to it')
    assert all_ok, run.stdout + run.stderr
