"""`piperack plant` runs the plant alone and prints a JSON summary."""
from __future__ import annotations

import json

from piperack.cli import plant_cmd


def test_zero_torque_run_reports_the_fall(capsys):
    assert plant_cmd.main(['--policy', 'zero', '--seconds', '1.0']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['reason'] == 'theta_limit' and out['t'] < 1.0
    assert out['max_wheel_slip_mps'] < 1e-2          # it rolls off, it does not slide off


def test_hold_run_keeps_theta(capsys):
    assert plant_cmd.main(['--seconds', '0.5']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['reason'] == 'none' and abs(out['theta_end'] - out['theta_start']) < 2e-3
