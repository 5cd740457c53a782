"""Stale and out-of-order data: the plant's state faults (piperack.sim.state_faults, seeded) on the
state messages the controllers receive, from sim 0.3 s of a lockstep Case-1 run (lockstep timeout
0.05 s, so a lost step costs little wall time, except where said).  Dropped states (random loss 10..60 %): the plant's
watchdog serves the unanswered steps (last command one period, then its safe default), the
controllers' watchdogs report gaps longer than 5 periods; the sweep measures the loss the closed loop
tolerates before a fall.  Delayed states (2 periods, within the controllers' 5-period watchdog; 8
periods, beyond it) and reordered states (an older state re-sent after the newer one).  All runs go
at once (module fixture): they spend their wall time mostly starting processes."""
from __future__ import annotations

import numpy as np
import pytest

from fault_helpers import hold_steps, run_together, steps
from system_helpers import scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
GROUP = 'stale data'
CASE1 = scenario('case1_stabilization.yaml')
START_S, DURATION_S = 0.3, 1.2
LOSSES = (0.1, 0.2, 0.4, 0.6)
TOLERATED_AT_LEAST = 0.2  # the requirement: no fall with up to 20 % of the states lost at random
COMMON = ('--set', f'state_faults.start={START_S}', '--set', 'state_faults.seed=3')
SHORT_WAIT = ('--set', 'run.lockstep_timeout_s=0.05')
CONTROLLER_WARN = 'WARN: no fresh state for more than 5 control periods'
# 'outage': no state at all from START_S to here (15 periods: beyond the watchdog).  Its lockstep timeout,
# 0.2 s, is long enough that a controller falls back into its hold only if it gets no CPU for 1 s.
OUTAGE_END_S = 0.45
# name -> (state_faults setting, sim duration, other arguments).  The 8-period delay keeps the default
# lockstep timeout (the plant waits for the controllers' watchdog holds, so their effect does not depend
# on the machine's speed) and runs 1.5 s (the hold must keep the rover up well past the onset).
CASES = {**{f'loss{int(100 * p)}': (f'drop_probability={p}', DURATION_S, SHORT_WAIT) for p in LOSSES},
         'delay2': ('delay_steps=2', DURATION_S, SHORT_WAIT), 'reorder': ('reorder_probability=0.5', DURATION_S,
                                                                          SHORT_WAIT),
         'delay8': ('delay_steps=8', 1.5, ()),
         'outage': ('drop_probability=1.0', DURATION_S, ('--set', 'run.lockstep_timeout_s=0.2',
                                                        '--set', f'state_faults.end={OUTAGE_END_S}'))}


@pytest.fixture(scope='module')
def stale_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp('stale')
    names = list(CASES)
    runs = run_together([(CASE1, root / name, i, ('--duration', str(CASES[name][1]), *COMMON, *CASES[name][2],
                                                  '--set', f'state_faults.{CASES[name][0]}'))
                         for i, name in enumerate(names)], parallel=len(names))
    return dict(zip(names, runs))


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


def test_random_loss_sweep(reliability, clean_case1, stale_runs):
    outcomes = [_outcome(clean_case1)] + [_outcome(stale_runs[f'loss{int(100 * p)}']) for p in LOSSES]
    levels = (0.0,) + LOSSES
    tolerated = max((p for p, o in zip(levels, outcomes) if not o['fell'] and o['exit'] == 0), default=None)
    fell_at = [p for p, o in zip(levels, outcomes) if o['fell']]
    ok_all = True
    for p, o in zip(levels[1:], outcomes[1:]):
        # Safe degradation: no crash, every unanswered step served by the plant's watchdog and reported;
        # up to the tolerance asked for, no fall.
        ok = o['exit'] == 0 and o['faulted'] > 0 and o['plant_warn'] and (p > TOLERATED_AT_LEAST or not o['fell'])
        ok_all = ok_all and ok
        reliability(GROUP, f'{100 * p:.0f} % of the state messages to the controllers dropped at random (from '
                    f'sim {START_S} s, seeded)',
                    'the plant\'s watchdog serves the unanswered steps (last command, then safe default), WARN; '
                    f'no fall up to {100 * TOLERATED_AT_LEAST:.0f} % loss',
                    _measured(o), '1 period (last command), 2 to the safe default',
                    'the dropped states (the fault); none of the record', ok)
    ok = tolerated is not None and tolerated >= TOLERATED_AT_LEAST
    reliability(GROUP, 'random loss the closed loop tolerates (sweep 0 / ' + ' / '.join(
        f'{100 * p:.0f}' for p in LOSSES) + f' %, {DURATION_S - START_S:.1f} s of loss)',
                f'no fall at >= {100 * TOLERATED_AT_LEAST:.0f} % loss',
                'largest loss tested without a fall: ' + (f'{100 * tolerated:.0f} %' if tolerated is not None else
                                                         'none') +
                '; levels with a fall: ' + (', '.join(f'{100 * p:.0f} %' for p in fell_at) or 'none'),
                'n/a', 'n/a', ok)
    assert ok_all and ok, list(zip(levels, outcomes))


def test_delayed_and_reordered_states(reliability, stale_runs):
    cases = (('delay2', 'every state delayed 2 periods (within the controllers\' watchdog)',
              'the plant refuses the answers to stale states (stamp not the step\'s) and serves its safe default, '
              'WARN; no crash, no fall'),
             ('reorder', 'half of the steps: the previous state re-sent after the newer one',
              'the controllers never answer the older state anew (a stamp older than the last answered is '
              'ignored); no fall'))
    ok_all = True
    for name, fault, expected in cases:
        o = _outcome(stale_runs[name])
        if name == 'delay2':
            ok = o['exit'] == 0 and o['plant_warn'] and o['holds'] > 0 and not o['fell']
            safe = 'plant: 2 periods (last command, then safe default)'
        else:
            ok = o['exit'] == 0 and not o['fell']
            safe = 'n/a (the newest state is answered)'
        ok_all = ok_all and ok
        reliability(GROUP, f'{fault} (from sim {START_S} s)', expected, _measured(o), safe, 'none of the record', ok)
    assert ok_all, [stale_runs[n].stdout[-3000:] for n, _, _ in cases]


def test_the_controllers_resume_after_a_state_outage(reliability, stale_runs):
    """Every state lost for 15 periods: both controllers hold, then answer the states that come again.

    The plant publishes /clock(t_k) before the state of t_k, so a controller whose hold answered t_k
    must still take the state of t_k when it comes: were the hold's answer final, every later state
    would find its period answered already and the controller would hold for good (it did: neither
    answered a state after the outage).  The first states after it may still go to a hold: the plant
    steps on as soon as it has the hold's command, and a controller that takes the next /clock before
    the state is a period late (one or two states, on a loaded machine).  So the claim: each answers
    again, and from its first answer after the outage every state to the one before the last."""
    run = stale_runs['outage']
    o = _outcome(run)
    end_k = round(OUTAGE_END_S / 0.01)
    last = int(steps(run.series['truth']['t'])[-1])
    first, resumed = {}, {}
    for key in ('mpc', 'arm'):
        after = sorted(k for k in steps(run.series[key]['t']).tolist() if k >= end_k)
        first[key] = after[0] if after else None
        resumed[key] = bool(after) and set(range(after[0], last)) <= set(after)
    ok = o['exit'] == 0 and o['mpc_warn'] and o['arm_warn'] and all(resumed.values()) and not o['fell']
    reliability(GROUP, f'no state at all from sim {START_S} s to {OUTAGE_END_S} s (15 periods), then every state again',
                "the controllers' watchdogs hold (WARN), then both answer again, every state from their first "
                'answer after the outage on; no fall',
                f'{_measured(o)}; first answer after the outage (step {end_k} on): MPC step {first["mpc"]}, arm step '
                f'{first["arm"]}; every later step to {last - 1} answered: MPC {resumed["mpc"]}, arm {resumed["arm"]}',
                'controllers: 6 periods after the onset (their watchdog)', 'none of the record', ok)
    assert ok, (first, resumed, run.stdout[-3000:])


def test_state_staler_than_the_controllers_watchdog(reliability, stale_runs):
    o = _outcome(stale_runs['delay8'])
    ok = o['exit'] == 0 and o['mpc_warn'] and o['arm_warn'] and not o['fell']
    reliability(GROUP, f'every state delayed 8 periods (stamped t_(k-8): beyond the controllers\' 5-period watchdog; '
                f'from sim {START_S} s)',
                'the controllers\' watchdogs detect the stale state, WARN on /diagnostics, and hold (MPC: the '
                'brake request, the plant holds the wheels; arm: gravity compensation); no fall',
                _measured(o),
                'controllers: 6 periods after the onset (their watchdog)', 'none of the record', ok)
    assert ok, stale_runs['delay8'].stdout[-3000:]
