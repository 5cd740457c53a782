"""Solver trouble: the MPC forced infeasible by an impossible initial angle (beyond the 20 deg the
wheels can hold): soft constraints and a status on /mpc/status, never an exception; the plant reports
the fall and the run ends normally."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fault_helpers import run
from system_helpers import scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
THETA0 = 0.45  # rad, 25.8 deg
SOFTENED = 1.0  # MpcCommand.status_code of a softened solve


def test_infeasible_mpc_softens_and_reports(tmp_path, reliability):
    result = run(scenario('case1_stabilization.yaml'), tmp_path / 'run', 9, '--duration', '2',
                 '--set', f'plant.initial_theta={THETA0}', '--set', f'scenario.initial_theta={THETA0}')
    s, series = result.summary, result.series
    mpc, truth = series['mpc'], series['truth']
    softened = int(np.sum(mpc['status'] == SOFTENED))
    other = sorted({float(v) for v in mpc['status']} - {0.0, SOFTENED})
    answered = len(mpc['t']) >= len(truth['t']) - 1
    exception = 'Traceback' in result.stdout + result.stderr or '[mpc_node] ERROR' in result.stdout
    finished = 'scenario finished: finished: ' in result.stdout
    warned = 'WARN: MPC constraints softened' in (tmp_path / 'run' / 'logs' / 'mpc_node.log').read_text()
    ok = (result.returncode == 0 and softened > 0 and not other and answered and not exception and finished
          and s['fell'] and warned)
    reliability('solver trouble', f'MPC infeasible: initial theta {THETA0} rad ({math.degrees(THETA0):.1f} deg)',
                'soft constraints, status "softened" on /mpc/status and WARN on /diagnostics, never an exception; '
                'the plant reports the fall',
                f'exit {result.returncode}; {softened} of {len(mpc["t"])} MPC steps softened (slack up to '
                f'{float(np.max(mpc["slack_max"])):.2f}), other statuses {other or "none"}; WARN "MPC constraints '
                f'softened" on /diagnostics: {warned}; an answer every step: '
                f'{answered}; exception: {exception}; plant: fell at t = {truth["t"][-1]:.2f} s, run ended normally',
                'n/a (the state is unrecoverable: the wheels saturate from the first step)', 'none', ok)
    assert ok, result.stdout + result.stderr


def test_arm_controller_at_a_singularity_is_damped(tmp_path, reliability):
    """The arm stretched straight (every joint at 0: the E-E Jacobian loses rank) and held there, the rover
    locked (plant.hold_rover): the damped task inverse keeps the torques bounded."""
    straight = '[' + ', '.join(['0.0'] * 21) + ']'
    result = run(scenario('case1_stabilization.yaml'), tmp_path / 'run', 9, '--duration', '1',
                 '--set', f'plant.initial_arm_configuration={straight}', '--set', 'plant.hold_rover=true')
    arm = result.series['arm']
    damped = int(np.sum(arm['damping'] > 0.0))
    cond = arm['cond_J']
    exception = 'Traceback' in result.stdout + result.stderr or '[arm_controller_node] ERROR' in result.stdout
    answered = len(arm['t']) >= len(result.series['truth']['t']) - 1
    err = float(np.max(arm['ee_pos_err_m']))
    reported = '[arm_controller_node] WARN: E-E task near a singularity: damped least squares' in result.stdout
    ok = (result.returncode == 0 and damped == len(arm['t']) and answered and not exception and err < 1e-3
          and float(np.max(arm['saturated'])) == 0.0 and reported)
    reliability('solver trouble', 'arm controller at a singularity: arm stretched straight (q = 0) and held, '
                'rover locked (Case 1, 1 s)',
                'damped (mu^2 > 0 on the E-E task), reported on /diagnostics and /arm/status, no crash, no '
                'saturation',
                f'exit {result.returncode}; damping mu^2 = {float(np.max(arm["damping"])):.1e} in {damped} of '
                f'{len(arm["t"])} steps; cond(J B^-1/2) {np.min(cond):.3g} .. {np.max(cond):.3g} on /arm/status; '
                f'arm controller WARN "E-E task near a singularity: damped least squares": {reported}; max E-E '
                f'position error '
                f'{1e3 * err:.3f} mm; saturated steps {int(np.sum(arm["saturated"] > 0))}; exception: {exception}',
                'n/a (no degradation needed)', 'none', ok)
    assert ok, result.stdout + result.stderr
