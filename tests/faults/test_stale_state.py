"""Stale and out-of-order data: the plant's state faults (piperack.sim.state_faults, seeded) on the
state messages the controllers receive, from sim 0.3 s of a lockstep Case-1 run (lockstep timeout
0.05 s, so a lost step costs little wall time).  Dropped states (random loss 10..60 %): the plant's
watchdog serves the unanswered steps (last command one period, then its safe default), the
controllers' watchdogs report gaps longer than 5 periods; the sweep measures the loss the closed loop
tolerates before a fall.  Delayed states (8 periods, beyond the controllers' 5-period watchdog; 2
periods, within it) and reordered states (an older state re-sent after the newer one)."""
from __future__ import annotations

import numpy as np
import pytest

from fault_helpers import hold_steps, run_together, steps
from system_helpers import scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
GROUP = 'stale data'
CASE1 = scenario('case1_stabilization.yaml')
START_S, DURATION_S = 0.3, 1.5
LOSSES = (0.1, 0.2, 0.4, 0.6)
TOLERATED_AT_LEAST = 0.2  # the example: 20 % random loss
COMMON = ('--duration', str(DURATION_S), '--set', 'run.lockstep_timeout_s=0.05', '--set',
          f'state_faults.start={START_S}', '--set', 'state_faults.seed=3')
CONTROLLER_WARN = 'WARN: no fresh state for more than 5 control periods'


def _outcome(run) -> dict:
    s, truth = run.summary, run.series['truth']
    after = steps(truth['t']) >= round(START_S / 0.01)
    return {'exit': run.returncode, 'fell': bool(s.get('fell')), 'steps': int(s.get('steps', 0)),
            'faulted': int(s.get('state_faults_injected', 0)), 'holds': len(hold_steps(truth)),
            'timeouts': int(s.get('lockstep_timeouts', 0)),
            'theta': float(np.max(np.abs(truth['theta'][after]))) if after.any() else float('nan'),
            'mpc_warn': f'[mpc_node] {CONTROLLER_WARN}' in run.stdout,
            'arm_warn': f'[arm_controller_node] {CONTROLLER_WARN}' in run.stdout,
            'plant_warn': '[plant_node] WARN: no fresh command' in run.stdout,
            't_end': float(truth['t'][-1])}


def _measured(o: dict) -> str:
    return (f'exit {o["exit"]}; fell: {o["fell"]} (run ended at {o["t_end"]:.2f} s); {o["faulted"]} of the '
            f'{o["steps"]} steps faulted; plant: {o["holds"]} steps under its safe default, {o["timeouts"]} lockstep '
            f'timeouts, WARN "no fresh command": {o["plant_warn"]}; controllers\' watchdog WARN (> 5 periods '
            f'without state): MPC {o["mpc_warn"]}, arm {o["arm_warn"]}; max |theta| after the onset '
            f'{o["theta"]:.4f} rad')


def test_random_loss_sweep(tmp_path, reliability, clean_case1):
    runs = run_together([(CASE1, tmp_path / f'loss{int(100 * p)}', i, COMMON + (
        '--set', f'state_faults.drop_probability={p}')) for i, p in enumerate(LOSSES)])
    clean = _outcome(clean_case1)
    outcomes = [clean] + [_outcome(r) for r in runs]
    levels = (0.0,) + LOSSES
    tolerated = max((p for p, o in zip(levels, outcomes) if not o['fell'] and o['exit'] == 0), default=None)
    ok_all = True
    for p, o in zip(levels, outcomes):
        if p == 0.0:
            continue
        # Safe degradation: no crash, every unanswered step served by the plant's watchdog and reported;
        # up to the tolerance asked for, no fall.
        ok = o['exit'] == 0 and o['faulted'] > 0 and o['plant_warn'] and (p > TOLERATED_AT_LEAST or not o['fell'])
        ok_all = ok_all and ok
        reliability(GROUP, f'{100 * p:.0f} % of the state messages to the controllers dropped at random (from '
                    f'sim {START_S} s, seeded)',
                    'the plant\'s watchdog serves the unanswered steps (last command, then safe default), WARN; '
                    f'no fall up to {100 * TOLERATED_AT_LEAST:.0f} % loss',
                    _measured(o), '1 period (last command), 2 to the safe default', 'the dropped states (by design); '
                    'none of the record', ok)
    ok = tolerated is not None and tolerated >= TOLERATED_AT_LEAST
    reliability(GROUP, 'random loss the closed loop tolerates (sweep 0 / ' + ' / '.join(
        f'{100 * p:.0f}' for p in LOSSES) + ' %, 1.2 s of loss)',
                f'no fall at >= {100 * TOLERATED_AT_LEAST:.0f} % loss',
                'largest loss without a fall: ' + (f'{100 * tolerated:.0f} %' if tolerated is not None else 'none') +
                '; fell at: ' + (', '.join(f'{100 * p:.0f} %' for p, o in zip(levels, outcomes) if o['fell']) or
                                 'no level tested'), 'n/a', 'n/a', ok)
    assert ok_all and ok, [(p, o) for p, o in zip(levels, outcomes)]


def test_delayed_and_reordered_states(tmp_path, reliability):
    cases = (('delay_steps=8', 'every state delayed 8 periods (stamped t_(k-8): beyond the controllers\' 5-period '
              'watchdog)', 'the controllers\' watchdogs detect the stale state, WARN on /diagnostics, and hold '
              '(MPC: static wheel torque, arm: gravity compensation); the plant applies their holds; no crash'),
             ('delay_steps=2', 'every state delayed 2 periods (within the controllers\' watchdog)',
              'the plant refuses the answers to stale states (stamp not the step\'s) and serves its safe default, '
              'WARN; no crash'),
             ('reorder_probability=0.5', 'half of the steps: the previous state re-sent after the newer one',
              'the controllers never answer the older state anew (a stamp older than the last answered is '
              'ignored); no fall'))
    runs = run_together([(CASE1, tmp_path / f'case{i}', 4 + i, COMMON + ('--set', f'state_faults.{setting}'))
                         for i, (setting, _, _) in enumerate(cases)])
    ok_all = True
    for (setting, fault, expected), run in zip(cases, runs):
        o = _outcome(run)
        if setting == 'delay_steps=8':
            ok = o['exit'] == 0 and o['mpc_warn'] and o['arm_warn']
            safe = 'controllers: 6 periods after the onset (their watchdog)'
        elif setting == 'delay_steps=2':
            ok = o['exit'] == 0 and o['plant_warn'] and o['holds'] > 0
            safe = 'plant: 2 periods (last command, then safe default)'
        else:
            ok = o['exit'] == 0 and not o['fell']
            safe = 'n/a (the newest state is answered)'
        ok_all = ok_all and ok
        reliability(GROUP, f'{fault} (from sim {START_S} s)', expected, _measured(o), safe,
                    'none of the record', ok)
    assert ok_all, [run.stdout[-3000:] for run in runs]
