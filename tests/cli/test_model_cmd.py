"""`piperack model` prints the model summary: joints, masses, reach and the Case-1 start-pose geometry."""
import json
import subprocess
import sys

import pytest


def test_model_summary_json():
    out = subprocess.run([sys.executable, '-m', 'piperack.cli.main', 'model', '--json'],
                         capture_output=True, text=True, check=True, timeout=60).stdout
    s = json.loads(out)
    assert s['arm_joints'] == 21
    assert 0.68 <= s['arm_mass_kg'] <= 0.71
    assert s['robot_mass_kg'] == pytest.approx(11.3, abs=0.01)
    assert s['reach_m'] == pytest.approx(1.1, abs=0.05)
    assert s['start_pose']['theta_rad'] == pytest.approx(-0.1745)
    assert 0.2015 <= s['start_pose']['L_m'] <= 0.209


def test_unknown_command_fails_with_usage():
    res = subprocess.run([sys.executable, '-m', 'piperack.cli.main', 'nosuch'], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 2 and 'unknown command "nosuch"' in res.stderr
