"""Bad messages on every command topic, injected by a separate rclpy process into a running lockstep
Case-1 graph.  Malformed (NaN/Inf, wrong lengths, wrong or duplicate joint names, wrong frame): each
rejected with a WARN naming topic and reason, counted, never applied, so the run's truth is
bit-identical to an undisturbed run.  Absurd magnitudes (1e9 N m, well-formed): the plant's policy is
actuator saturation (docs/SYSTEM.md, plant_node): clipped to the torque limits, never rejected."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fault_helpers import LiveRun, domain, steps
from system_helpers import ROOT, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
GROUP = 'bad messages'
INJECTOR = Path(__file__).with_name('inject_commands.py')
PHYSICAL = ('t', 'theta', 'theta_dot', 'roll', 'tau_w1_applied', 'tau_w2_applied', 'ee_x', 'ee_y', 'ee_z')
def _inject(tmp_path, slot: int, kind: str):
    live = LiveRun.start(scenario('case1_stabilization.yaml'), tmp_path / 'run', slot, '--duration', '2')
    t_inject = live.wait_sim_time(0.2)
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain(slot)), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    env.pop('ROS_LOCALHOST_ONLY', None)
    out = tmp_path / 'injected.json'
    injector = subprocess.Popen([sys.executable, str(INJECTOR), kind, str(out)], cwd=ROOT, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    run = live.finish()
    log, _ = injector.communicate(timeout=90)
    assert injector.returncode == 0, log
    return run, json.loads(out.read_text()), t_inject


def _only_genuine_wheel_commands(run) -> bool:
    """Every wheel torque the plant applied is the MPC's answer of that step or, after a lockstep
    timeout, of the step before (held one period), clipped to the limit: never an injected value."""
    truth, mpc = run.series['truth'], run.series['mpc']
    answer = {int(k): (u1, u2) for k, u1, u2 in zip(steps(mpc['t']), mpc['u_tau1'], mpc['u_tau2'])}
    for k, a1, a2 in zip(steps(truth['t'][1:]) - 1, truth['tau_w1_applied'][1:], truth['tau_w2_applied'][1:]):
        options = [np.clip(answer[j], -1.0, 1.0) for j in (k, k - 1) if j in answer]
        if not any(np.allclose((a1, a2), o, rtol=0.0, atol=1e-12) for o in options):
            return False
    return True


def test_malformed_commands_are_rejected_never_applied(tmp_path, reliability, clean_case1):
    """The plant's command readers keep only the newest sample (QoS depth 1, "latest" in
    piperack.nodes.common): an injected message that a genuine command of the same step overtakes
    before the plant takes it is displaced, never seen; the injector re-sends it until its rejection
    shows on /diagnostics.  Every message is rejected with its exact reason and none is applied: every
    applied wheel torque is a genuine MPC answer.  The reverse displacement (an injected message
    overtaking the genuine command) costs a lockstep timeout and one period of the held command: the
    truth then departs from the undisturbed run's by that period; it is measured, not hidden."""
    run, injected, _ = _inject(tmp_path, 6, 'malformed')
    sent = injected['sent']
    s = run.summary
    truth, clean = run.series['truth'], clean_case1.series['truth']
    identical = all(np.array_equal(truth[k], clean[k]) for k in PHYSICAL)
    deviation = float(np.max(np.abs(truth['theta'] - clean['theta']))) if len(truth['t']) == len(clean['t']) \
        else float('inf')
    genuine = _only_genuine_wheel_commands(run) and all(np.all(np.isfinite(truth[k])) for k in PHYSICAL)
    to_plant = sum(n for t in ('/rover/wheel_torques', '/arm/joint_torques') for _, _, n, _ in sent[t])
    base = run.returncode == 0 and genuine and not s['fell'] and s['commands_rejected'] <= to_plant
    all_ok = base
    for topic, messages in sent.items():
        reader = 'arm_controller_node' if topic == '/mpc/stabilizing_force' else 'plant_node'
        for label, reason, sends, seen in messages:
            diag = seen and f'[{reader}] WARN: rejected {topic}: {reason}' in run.stdout
            all_ok = all_ok and diag
            reliability(GROUP, f'{topic}: {label} (stamped with the current step)',
                        'rejected with a WARN naming topic and reason, never applied (no jump in the truth)',
                        f'{reader} WARN "rejected {topic}: {reason}": {diag} (sent {sends}x until seen); every '
                        f'applied wheel torque a genuine MPC answer: {genuine}',
                        '0 periods (never applied)',
                        f'none; in this run {s["lockstep_timeouts"]} lockstep timeout(s) (a genuine command '
                        f'displaced by an injected one), truth vs undisturbed run: bit-identical {identical}, '
                        f'max |d theta| {deviation:.1e} rad', base and diag)
    print(f'plant rejected {s["commands_rejected"]} of the {to_plant} malformed commands sent to it; '
          f'lockstep timeouts {s["lockstep_timeouts"]}; max |theta - undisturbed| {deviation:.2e} rad')
    assert all_ok, run.stdout + run.stderr


@pytest.mark.xfail(strict=True, reason='measured: 1e9 N m (10 sends per topic) is clipped to the limits (wheels '
                   '1 N m, arm 10 N m per joint) with no diagnostic at all (plant_node reports no WARN, '
                   'commands_rejected 0); the saturated arm torques from an outside publisher tip the rover: '
                   'fell (wheel_2_off) at t = 1.80 s of a 2 s Case-1 run')
def test_absurd_torques_are_clipped_to_the_limits(tmp_path, reliability, clean_case1):
    """Well-formed commands of absurd magnitude: the plant's policy is actuator saturation (clip to the
    limits).  Expected by the reliability issue: with a diagnostic, and no jump in the truth."""
    from piperack.core import model as rm
    from piperack.sim.params import PlantParams
    run, injected, t_inject = _inject(tmp_path, 7, 'absurd')
    s = run.summary
    params, model = PlantParams(), rm.load_robot_model()
    arm_limit = np.minimum(params.arm_torque_limit, model.effort_limit)
    peak = injected['peak_effort']
    arm_peak = np.array([peak[n] for n in model.joint_names])
    wheel_peak = max(peak[n] for n in rm.WHEEL_JOINTS)
    truth, clean = run.series['truth'], clean_case1.series['truth']
    n = min(len(truth['t']), len(clean['t']))
    tau = np.stack([truth['tau_w1_applied'], truth['tau_w2_applied']])
    differs = steps(truth['t'][:n][np.any(tau[:, :n] != np.stack([clean['tau_w1_applied'],
                                                                   clean['tau_w2_applied']])[:, :n], axis=0)])
    jump = float(np.max(np.abs(np.diff(truth['theta_dot']))))
    jump_clean = float(np.max(np.abs(np.diff(clean['theta_dot']))))
    clipped = bool(np.all(np.abs(tau) <= params.wheel_torque_limit) and wheel_peak <= params.wheel_torque_limit
                   and np.all(arm_peak <= arm_limit + 1e-9))
    warned = any(f'[plant_node] WARN: ' in line and topic in line for line in run.stdout.splitlines()
                 for topic in ('/rover/wheel_torques', '/arm/joint_torques'))
    ok = run.returncode == 0 and clipped and warned and not s['fell']
    reliability(GROUP, '/rover/wheel_torques and /arm/joint_torques: 1e9 N m, well-formed, current stamp',
                'clipped to the torque limits (the plant\'s actuator saturation) with a diagnostic; no jump, '
                'no fall',
                f'applied |tau_w| <= {np.abs(tau).max():.3f} N m (limit {params.wheel_torque_limit}), arm '
                f'|tau| / limit <= {np.max(arm_peak / arm_limit):.3f}; the injected command won the step at '
                f'{differs.size} step(s); max per-step |d theta_dot| {jump:.4f} rad/s (undisturbed run '
                f'{jump_clean:.4f}); plant WARN: {warned}; fell: {s["fell"]}'
                + (f' at t = {truth["t"][-1]:.2f} s (injection from sim t >= {t_inject:.2f} s)' if s['fell'] else ''),
                '0 periods (clipped at once)', 'none', ok)
    assert ok, run.stdout + run.stderr
