"""Multi-host deployment on three network namespaces (the nodes spread over more than one machine).

plant host (plant_node, recorder) and controller host (mpc, arm controller, Zenoh bridge and router)
exchange ROS 2 traffic over the robot network only; the monitoring host sees telemetry through Zenoh
only. Cutting the monitoring link must not disturb control, and telemetry resumes when it returns.
Needs root; where namespaces cannot be made the test is reported as not run, with the reason.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from piperack import resources
from piperack.runtime.dds import without_dds_settings

from netns import MONITOR_NET, ROBOT_NET, Topology, unavailable_reason

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[2]
PY = [sys.executable, '-m', 'piperack.cli.main']
ROUTER = f'tcp/{MONITOR_NET["control"]}:7447'


class Telemetry:
    """The samples of a ``piperack telemetry --json`` process, each with its arrival time here (wall clock).

    A sample's ``sent`` is the bridge's stamp at its reception from ROS (every network namespace shares
    the machine's clock).  Only that stamp says when a sample left: a loaded machine can delay the
    telemetry process, and this reader, well after the bytes crossed the link.
    """

    def __init__(self, proc: subprocess.Popen):
        self.proc, self.samples = proc, []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            self.samples.append((time.time(), json.loads(line)))

    def first_sent_after(self, t: float) -> tuple[float, dict] | None:
        """(arrival, sample) of the first sample the bridge sent after ``t`` (wall clock), if any."""
        return next(((when, s) for when, s in list(self.samples) if s['sent'] is not None and s['sent'] > t), None)


@pytest.fixture
def topology():
    reason = unavailable_reason()
    if reason:
        pytest.skip(f'not run: {reason}')
    topo = Topology.create(f'{os.getpid() % 10000}')
    yield topo
    topo.destroy()


def scenario_file(tmp_path: Path) -> Path:
    """Case 1 with the Zenoh bridge: a client of the router on the controller host."""
    data = yaml.safe_load(resources.config_path('case1_stabilization.yaml').read_text())
    data['/**']['ros__parameters']['run']['duration'] = 8.0
    data['/**']['ros__parameters']['scenario']['description_file'] = str(resources.config_path('robot.yaml'))
    data['zenoh_bridge_node'] = {'ros__parameters': {'use_sim_time': True, 'bridge': {
        'mode': 'client', 'connect': ['tcp/127.0.0.1:7447'], 'allow': ['/clock', '/plant/truth', '/joint_states']}}}
    path = tmp_path / 'case1_multihost.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_three_hosts_dds_on_robot_network_telemetry_over_zenoh(topology, tmp_path):
    scen, deployment = scenario_file(tmp_path), resources.config_path('deployment_netns.yaml')
    procs: list[subprocess.Popen] = []

    def start(host, args, **kw):
        proc = subprocess.Popen([*topology.prefix(host), *args], cwd=ROOT, text=True, **kw)
        procs.append(proc)
        return proc

    try:
        start('control', [*PY, 'zenoh-router', '--listen', 'tcp/127.0.0.1:7447', '--listen', ROUTER],
              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        control = start('control', [*PY, 'run', str(scen), '--deployment', str(deployment), '--host', 'control_host',
                                    '--run-dir', str(tmp_path / 'control'), '--quiet'],
                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        plant = start('plant', [*PY, 'run', str(scen), '--deployment', str(deployment), '--host', 'plant_host',
                                '--run-dir', str(tmp_path / 'plant'), '--quiet'],
                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        telemetry = Telemetry(start('monitor', [*PY, 'telemetry', '--connect', ROUTER, '--topic', '/clock', '--json',
                                                '--timeout', '240'], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL))
        # The probe listens as a default participant would (every interface, multicast discovery), not
        # with the suite's loopback-only environment, which could not hear the robot network anyway.
        default_dds = without_dds_settings(os.environ)
        dds_probe = start('monitor', [sys.executable, '-c', DDS_PROBE], stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, env={**default_dds, 'ROS_DOMAIN_ID': '91',
                                                         'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
        deadline = time.monotonic() + 180
        while not telemetry.samples and time.monotonic() < deadline and plant.poll() is None:
            time.sleep(0.2)
        assert telemetry.samples, 'no telemetry reached the monitoring host'
        # The cut, measured where it happens: the monitoring host's interface counts every byte it receives.
        topology.set_link('monitor', 'm', up=False)
        at_cut = topology.link_counters('monitor', 'm')
        time.sleep(3.0)
        before_restore = topology.link_counters('monitor', 'm')
        restored = time.time()
        topology.set_link('monitor', 'm', up=True)
        while telemetry.first_sent_after(restored) is None and time.time() - restored < 30:
            time.sleep(0.2)
        resumed = telemetry.first_sent_after(restored)
        plant_out, _ = plant.communicate(timeout=240)
        control_out, _ = control.communicate(timeout=60)
        probe_out, _ = dds_probe.communicate(timeout=60)
        robot_counters = topology.link_counters('plant', 'r')
        monitor_counters = topology.link_counters('control', 'm')
        addresses = {h: topology.addresses(h) for h in ('plant', 'control', 'monitor')}
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
    print(f'hosts: {addresses}')
    print(f'robot network, plant host {ROBOT_NET["plant"]} <-> controller host {ROBOT_NET["control"]}: '
          f'{robot_counters}')
    print(f'monitoring network, controller host {MONITOR_NET["control"]} <-> monitoring host '
          f'{MONITOR_NET["monitor"]}: {monitor_counters}')
    received_during_cut = before_restore['rx_bytes'] - at_cut['rx_bytes']
    resumed_after = None if resumed is None else resumed[0] - restored
    print(f'telemetry: {len(telemetry.samples)} /clock samples on the monitoring host; {received_during_cut} bytes '
          'received by its interface during the 3 s cut; '
          + (f'the first sample sent after the link returned arrived {resumed_after:.2f} s after it'
             if resumed_after is not None else 'no sample sent after the link returned arrived'))
    assert plant.returncode == 0, plant_out
    assert control.returncode == 0, control_out
    summary = json.loads((tmp_path / 'plant' / 'summary.json').read_text())
    assert summary['fell'] is False and summary['lockstep_timeouts'] == 0 and summary['steps'] == 801
    assert abs(summary['theta_final_rad']) < 1e-3
    assert robot_counters['rx_bytes'] > 100_000 and robot_counters['tx_bytes'] > 100_000
    assert ROBOT_NET['plant'] in addresses['plant'] and MONITOR_NET['monitor'] in addresses['monitor']
    assert monitor_counters['tx_bytes'] > 10_000  # Zenoh telemetry to the monitoring host
    assert 'received 0' in probe_out, f'the monitoring host heard DDS: {probe_out}'
    assert received_during_cut == 0, 'the monitoring link carried traffic while it was down'
    assert resumed is not None, 'no telemetry sent after the link returned reached the monitoring host in 30 s'


DDS_PROBE = '''
import time, rclpy
from rosgraph_msgs.msg import Clock
rclpy.init()
node = rclpy.create_node('monitor_dds_probe')
got = []
node.create_subscription(Clock, '/clock', got.append, 10)
end = time.time() + 20
while time.time() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
print('received', len(got), flush=True)
'''
