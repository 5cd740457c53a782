"""`piperack assist`: the start's static holding torque, the internal-motion bound, and the holding
threshold in the physics plant (in-process lockstep chain)."""
import json

import pytest

from piperack import resources
from piperack.cli import assist_cmd

CASE1 = resources.config_path('case1_stabilization.yaml')


@pytest.fixture(scope='module')
def holds():
    """assist_cmd.holds, each (scenario, overrides, limit, F_p) answered once per module: every answer is
    one in-process lockstep run of Case 1, deterministic, so the tests below share them."""
    answers: dict[tuple, bool] = {}

    def memo(scenario, overrides, tau, arm_force):
        key = (str(scenario), tuple(overrides), f'{tau:.6g}', arm_force)  # holds() sets the limit as '%.6g'
        if key not in answers:
            answers[key] = assist_cmd.holds(scenario, overrides, tau, arm_force)
        return answers[key]
    return memo


def test_start_bounds_of_case1():
    b = assist_cmd.start_bounds(CASE1, [])
    # the static holding torque per side at the Case-1 start, M g L sin / (2 R_p / R_w) (docs/ROBOT.md):
    assert b['tau_hold_Nm'] == pytest.approx(0.4966, rel=0.01)
    assert b['I_pipe_kgm2'] == pytest.approx(0.793, abs=0.002)
    # holding the E-E pose leaves the arm a fraction of its free internal motion
    assert 0.0 < b['internal_rate_ee_held_radps'] < 0.5 * b['internal_rate_free_radps']


@pytest.mark.slow
def test_the_arm_does_not_lower_the_wheels_holding_limit(holds):
    # Just below the static holding torque the rover falls with the arm's weight-shift task as without it:
    # internal motion cannot change the momentum about the pipe (docs/STABILIZATION.md, "The bound").
    for arm_force in (True, False):
        assert not holds(CASE1, [], 0.49, arm_force)
        assert holds(CASE1, [], 0.52, arm_force)


@pytest.mark.slow
def test_cli_writes_json(tmp_path, capsys, holds, monkeypatch):
    """The command bisects the holding limit in the physics plant and writes it.  Its bracket is the one
    of the test above (it tries 0.52 N m, then 0.49), so the runs it asks for are the ones that test made
    (the same deterministic runs: ``holds``); the bisection, the output and the JSON are the CLI's."""
    monkeypatch.setattr(assist_cmd, 'holds', holds)
    out = tmp_path / 'assist.json'
    assert assist_cmd.main([str(CASE1), '--low', '0.46', '--high', '0.52', '--tol', '0.05', '--out', str(out)]) == 0
    result = json.loads(out.read_text())
    assert 0.46 < result['threshold_with_arm_force_Nm'] <= 0.52
    assert result['threshold_with_arm_force_Nm'] == result['threshold_without_arm_force_Nm']
    assert 'tau_hold_Nm' in capsys.readouterr().out
