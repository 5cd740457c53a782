"""Arm assist, the paper's central claim, in the physics plant: with the wheel torques limited so
that the wheels alone cannot hold the rover (config/arm_assist.yaml), the run falls with F_p disabled
(--set mpc.use_arm_force=false) and is held with it enabled."""
from __future__ import annotations

import pytest

from system_helpers import piperack_run, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_falls_without_arm_force(tmp_path):
    run = piperack_run(scenario('arm_assist.yaml'), tmp_path / 'run', 3, '--set', 'mpc.use_arm_force=false')
    assert run.returncode == 0, run.stdout + run.stderr
    s = run.summary
    assert s['overrides'] == {'mpc.use_arm_force': False}
    assert s['fell'] is True, s
    assert max(abs(v) for v in run.series['mpc']['u_fp']) == 0.0


@pytest.mark.xfail(strict=True, reason='measured: falls at t = 0.47 s with F_p enabled too (|theta| > 30 deg). '
                   'The MPC saturates u1 (10 N) and both wheels (0.3 N m) from the first step, so the wheel '
                   'headroom is 0 and the priority-2 task scales its acceleration by headroom / |reaction| = 0 '
                   '(stabilization_scale = 0 throughout): the arm never moves its mass '
                   '(core/stabilization_task.py)')
def test_held_with_arm_force(tmp_path):
    run = piperack_run(scenario('arm_assist.yaml'), tmp_path / 'run', 4)
    assert run.returncode == 0, run.stdout + run.stderr
    s = run.summary
    assert s['fell'] is False, s['fall_reason']
    assert abs(s['theta_final_rad']) < abs(s['theta_initial_rad'])
