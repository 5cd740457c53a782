"""`piperack run` leaves the launcher's process as it found it (piperack.launch.run, launch.supervise):
os.environ, the SIGINT handler and rclpy, whether ``run()`` returns or raises.  Only the launcher's
own monitor node starts: the run fails before any node process does."""
from __future__ import annotations

import os
import signal

import pytest
import rclpy

from piperack import resources
from piperack.launch import run as launch_run
from piperack.launch.supervise import RunFailed

pytestmark = pytest.mark.ros


@pytest.fixture
def caller(monkeypatch):
    """The caller's own SIGINT handler, and a ROS environment the run must override and give back."""
    monkeypatch.setenv('ROS_DOMAIN_ID', '3')
    monkeypatch.setenv('ROS_LOCALHOST_ONLY', '1')
    monkeypatch.delenv('ROS_LOG_DIR', raising=False)

    def handler(signum, frame):
        pass

    previous = signal.signal(signal.SIGINT, handler)
    yield handler
    signal.signal(signal.SIGINT, previous)


def _options(tmp_path):
    return launch_run.RunOptions(scenario=resources.config_path('case1_stabilization.yaml'), run_dir=tmp_path,
                                 domain_id=7, say=lambda s: None)


def test_a_failed_run_returns_with_the_process_as_it_was(caller, tmp_path, monkeypatch):
    handler, environ = caller, dict(os.environ)
    inside = {}

    def domain_taken(monitor, domain):
        inside.update(environ=dict(os.environ), sigint=signal.getsignal(signal.SIGINT), ok=rclpy.ok())
        raise RunFailed(f'ROS_DOMAIN_ID={domain} is in use')

    monkeypatch.setattr(launch_run, 'check_domain_free', domain_taken)
    result = launch_run.run(_options(tmp_path))
    assert result.exit_code == launch_run.EXIT_FAILED and 'in use' in result.message
    # During the run the launcher's rclpy ran in the run's domain and caught Ctrl-C itself ...
    assert inside['ok'] and inside['sigint'] is not handler
    assert inside['environ']['ROS_DOMAIN_ID'] == '7' and 'ROS_LOCALHOST_ONLY' not in inside['environ']
    assert inside['environ']['ROS_LOG_DIR'] == str(tmp_path / 'ros_log')
    # ... and after it, everything is the caller's again.
    assert dict(os.environ) == environ
    assert signal.getsignal(signal.SIGINT) is handler
    assert not rclpy.ok()


def test_a_run_that_raises_leaves_the_process_as_it_was(caller, tmp_path, monkeypatch):
    handler, environ = caller, dict(os.environ)

    class BrokenMonitor:
        def __init__(self, *args):
            raise RuntimeError('no monitor')

    monkeypatch.setattr(launch_run, 'Monitor', BrokenMonitor)
    with pytest.raises(RuntimeError, match='no monitor'):
        launch_run.run(_options(tmp_path))
    assert dict(os.environ) == environ
    assert signal.getsignal(signal.SIGINT) is handler
    assert not rclpy.ok()


def test_the_nodes_are_stopped_even_when_the_final_accounting_fails(caller, tmp_path, monkeypatch):
    """An exception while the run is being closed (here reading the nodes' CPU) must not orphan the node
    processes: they are stopped all the same, and the exception still reaches the caller."""
    stopped = []

    class Supervisor:
        processes: list = []

        def __init__(self, *args):
            pass

        def start(self, *args):
            pass

        def stop_all(self):
            stopped.append(True)

    def broken_cpu(*args):
        raise RuntimeError('no /proc')

    def not_connected(*args):
        raise RunFailed('the graph did not connect')

    monkeypatch.setattr(launch_run, 'Supervisor', Supervisor)
    monkeypatch.setattr(launch_run, 'write_nodes', lambda *args: None)
    monkeypatch.setattr(launch_run, 'wait_connected', not_connected)
    monkeypatch.setattr(launch_run, 'cpu_seconds', broken_cpu)
    with pytest.raises(RuntimeError, match='no /proc'):
        launch_run.run(_options(tmp_path))
    assert stopped == [True]
    assert not rclpy.ok()
