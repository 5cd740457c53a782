"""The nodes are thin wrappers and lockstep is deterministic: a distributed lockstep run (every node
its own process over DDS) gives bit-identical plant truth to the same chain of core calls in one
process (piperack.launch.inprocess)."""
from __future__ import annotations

import numpy as np
import pytest

from piperack.launch.inprocess import run_inprocess

from system_helpers import piperack_run, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_distributed_lockstep_equals_the_in_process_chain(tmp_path):
    path = scenario('case2_nominal.yaml')   # the planner, the whole-arm reference and the MPC all run
    run = piperack_run(path, tmp_path / 'run', 5, '--duration', '1.0')
    assert run.returncode == 0, run.stdout + run.stderr
    local_series = run_inprocess(path, duration=1.0).series
    distributed, local = run.series['truth'], local_series['truth']
    assert distributed['t'].size == local['t'].size == 101
    for name in ('theta', 'theta_dot', 'roll', 'tau_w1_applied', 'tau_w2_applied', 'ee_x', 'ee_y', 'ee_z',
                 'wheel_1_normal_N', 'min_obstacle_distance_m'):
        assert np.array_equal(distributed[name], local[name]), name
    # and the MPC's commands u = (F_p, tau_1, tau_2), step for step
    commands, local_commands = run.series['mpc'], local_series['mpc']
    assert commands['t'].size == local_commands['t'].size == 101
    for name in ('t', 'u_fp', 'u_tau1', 'u_tau2'):
        assert np.array_equal(commands[name], local_commands[name]), name
