"""Watchdogs and malformed messages on the running graph: a controller that stops answering makes
the plant report a lockstep timeout and hold its safe default (never a silent hang), and a malformed
command is rejected with a diagnostic, never applied; the run recovers and ends normally.

The malformed publisher (a node of this test process) joins the run's domain before the run starts:
a participant that joins late is discovered by the others only at their next periodic announcement
(up to 3 s), and the run must still be going when its commands arrive."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time

import pytest

from system_helpers import ROOT, Run, command, domain, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SLOT = 26


@pytest.fixture
def malformed_publisher(monkeypatch):
    """A node of this test process in the run's domain, publishing on /rover/wheel_torques; call it to
    send a NaN and an absurd effort (once the plant and the arm controller are matched)."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    from sensor_msgs.msg import JointState

    from piperack.nodes import common
    from piperack.nodes import conversions as cv
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=domain(SLOT))
    node = rclpy.create_node('malformed_publisher', context=context)
    pub = node.create_publisher(JointState, '/rover/wheel_torques', common.RELIABLE)

    def publish() -> None:
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:  # plant and arm
            time.sleep(0.05)
        for effort in ((math.nan, 0.0), (1.0e9, 0.0), (math.nan, 0.0)):
            pub.publish(cv.joint_state_msg(0, cv.EQUIVALENT_WHEELS, effort=effort))
            time.sleep(0.1)
    try:
        yield publish
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_stalled_controller_and_malformed_command(tmp_path, malformed_publisher):
    run_dir = tmp_path / 'run'
    proc = subprocess.Popen(command(scenario('case1_stabilization.yaml'), run_dir, SLOT, '--duration', '5'),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:
            if line.startswith('sim time') and not line.startswith('sim time 0.00'):
                break
        mpc = json.loads((run_dir / 'nodes.json').read_text())['mpc_node']['pid']
        os.kill(mpc, signal.SIGSTOP)
        malformed_publisher()
        time.sleep(3.0)  # > run.lockstep_timeout_s
        os.kill(mpc, signal.SIGCONT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    run = Run(proc.returncode, out, err, run_dir)
    assert run.returncode == 0, out + err
    s = run.summary
    assert s['lockstep_timeouts'] >= 1 and s['watchdog_holds'] >= 1
    assert s['commands_rejected'] >= 3
    assert '[plant_node] WARN: lockstep timeout: no wheel' in out   # and arm: it waits for the MPC
    assert '[plant_node] WARN: rejected /rover/wheel_torques: effort: non-finite value at index 0' in out
    assert '[plant_node] WARN: rejected /rover/wheel_torques: effort of wheel_1 = 1e+09 N m exceeds the limit' in out
    assert '[plant_node] WARN: no fresh command: safe default for wheel' in out
    assert s['steps'] == 501 and s['fell'] is False
    truth = run.series['truth']
    assert not any(math.isnan(v) for v in truth['tau_w1_applied'])  # the NaN never reached the plant
