"""Separate processes: synthetic ROS publisher -> zenoh_bridge_node -> Zenoh client in this process.

Checks that every published sample of /joint_states and /rover/odom arrives and decodes (rosbags Jazzy
typestore) to exactly the published values, that /probe/wrench is downsampled to its configured rate,
that keys and liveliness tokens are the zenoh-bridge-ros2dds ones, that drop counters reach
/diagnostics, and that `piperack telemetry --json` decodes the same values.
"""
from __future__ import annotations

import json
import threading

import pytest
from rosbags.typesys import Stores, get_typestore

from piperack.bridge.synthetic import TOPIC_TYPES, fields, seq_of
from piperack.bridge.telemetry import to_plain
from piperack.bridge.tokens import QosKey, parse_route_token, plugin_token, route_token

from bridge_helpers import PYTHON, bridge_args, client_session, free_port, ros_env, wait_for, write_bridge_params

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(90)]

RATES = {'/joint_states': 100.0, '/rover/odom': 50.0, '/probe/wrench': 100.0}
WRENCH_MAX_HZ = 20.0
DURATION_S = 3.0
# RIHS01 hashes of the Jazzy types, as rclpy's graph reports them (topic_type_hash)
HASHES = {
    'sensor_msgs/msg/JointState': 'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e',
    'nav_msgs/msg/Odometry': 'RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0',
    'geometry_msgs/msg/WrenchStamped':
        'RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77',
}


def assert_same(decoded, expected, path=''):
    """Decoded plain values equal the published ones, field by field (floats bit for bit)."""
    if isinstance(expected, dict):
        for key, value in expected.items():
            assert_same(decoded[key], value, f'{path}.{key}')
    elif isinstance(expected, list):
        assert len(decoded) == len(expected), path
        for i, (d, e) in enumerate(zip(decoded, expected)):
            assert_same(d, e, f'{path}[{i}]')
    else:
        assert decoded == expected, f'{path}: {decoded!r} != {expected!r}'


@pytest.fixture(scope='module')
def run(module_processes, tmp_path_factory):
    """Bridge + synthetic publisher + a Zenoh client here; returns what the client saw."""
    processes = module_processes
    tmp_path = tmp_path_factory.mktemp('forwarding')
    port = free_port()
    endpoint = f'tcp/127.0.0.1:{port}'
    env = ros_env()
    params = write_bridge_params(tmp_path / 'bridge.yaml', listen=[endpoint],
                                 allow=['/joint_states', '/rover/.*', '/probe/wrench', '/diagnostics'],
                                 max_frequencies=[f'/probe/wrench={WRENCH_MAX_HZ:g}'])
    bridge = processes.start('bridge', bridge_args(params), env)
    session = client_session(endpoint)
    lock = threading.Lock()
    tokens: list[str] = []
    samples: dict[str, list[bytes]] = {}

    def on_token(sample):
        with lock:
            tokens.append(str(sample.key_expr))

    def on_data(sample):
        with lock:
            samples.setdefault(str(sample.key_expr), []).append(sample.payload.to_bytes())

    liveliness = session.liveliness().declare_subscriber('@/*/@ros2_lv/**', on_token, history=True)
    subscriber = session.declare_subscriber('**', on_data)
    telemetry = processes.start('telemetry', [
        PYTHON, '-m', 'piperack.cli.main', 'telemetry', '--connect', endpoint, '--topic', '/joint_states',
        '--json', '--count', '5', '--timeout', '40'], env)
    publisher = processes.start('publisher', [
        PYTHON, '-m', 'piperack.bridge.synthetic', '--duration', str(DURATION_S),
        *[a for t, hz in RATES.items() for a in ('--rate', f'{t}={hz:g}')]], env)
    publisher.wait(timeout=45)
    published = json.loads(processes.output(publisher)[0].strip().splitlines()[-1])
    expected_counts = {t: int(DURATION_S * hz) for t, hz in RATES.items()}

    def diagnostics_final():
        """The last /diagnostics sample shows every published sample received by the bridge."""
        with lock:
            raw = list(samples.get('diagnostics', []))
        if not raw:
            return None
        msg = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(raw[-1], 'diagnostic_msgs/msg/DiagnosticArray')
        stats = {s.name.split(': ', 1)[1]: {kv.key: kv.value for kv in s.values}
                 for s in msg.status if ': ' in s.name}
        # every sample received by the bridge and accounted for (the worker may still be putting)
        done = all(stats.get(t, {}).get('received') == str(n)
                   and sum(int(stats[t][k]) for k in ('forwarded', 'downsampled', 'dropped')) == n
                   for t, n in expected_counts.items())
        return stats if done else None

    wait_for(lambda: diagnostics_final() is not None, 15, 'final /diagnostics counters')
    telemetry.wait(timeout=30)
    liveliness.undeclare()
    subscriber.undeclare()
    zid = str(next(iter(session.info.peers_zid())))
    session.close()
    assert bridge.poll() is None, processes.output(bridge)[1]
    diagnostics = diagnostics_final()
    with lock:
        return {'zid': zid, 'tokens': list(tokens), 'samples': dict(samples), 'published': published,
                'expected': expected_counts, 'diagnostics': diagnostics,
                'telemetry': processes.output(telemetry), 'telemetry_rc': telemetry.returncode}


def test_forwarding_end_to_end(run):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    assert run['published']['matched']
    assert run['published']['published'] == run['expected']

    # keys: topic without the leading slash; payload: CDR that rosbags decodes to the published values
    for topic in ('/joint_states', '/rover/odom', '/probe/wrench'):
        raw = run['samples'][topic[1:]]
        decoded = [to_plain(typestore.deserialize_cdr(b, TOPIC_TYPES[topic])) for b in raw]
        seqs = [seq_of(topic, d) for d in decoded]
        for seq, msg in zip(seqs, decoded):
            assert_same(msg, fields(topic, seq), topic)
            stamp_ns = msg['header']['stamp']['sec'] * 10**9 + msg['header']['stamp']['nanosec']
            assert stamp_ns == round(seq * 1e9 / RATES[topic])
        if topic == '/probe/wrench':
            n = run['expected'][topic]
            # downsampled to 20 Hz from 100 Hz: about one sample in 5 (the bridge's receive window may
            # stretch under load, hence the margin; without downsampling all 300 would arrive)
            assert 0 < len(seqs) <= 1.5 * n * WRENCH_MAX_HZ / RATES[topic] + 1
            assert seqs == sorted(seqs)
        else:
            assert seqs == list(range(run['expected'][topic])), f'{topic}: lost or reordered samples'
        print(f'{topic}: {len(seqs)} received of {run["expected"][topic]} published')

    stats = run['diagnostics']
    assert stats['/joint_states']['forwarded'] == str(run['expected']['/joint_states'])
    assert stats['/joint_states']['dropped'] == '0'
    wrench = stats['/probe/wrench']
    assert int(wrench['forwarded']) + int(wrench['downsampled']) == run['expected']['/probe/wrench']
    assert int(wrench['forwarded']) == len(run['samples']['probe/wrench'])


def test_tokens_are_zenoh_bridge_ros2dds_tokens(run):
    zid = run['zid']
    tokens = set(run['tokens'])
    assert plugin_token(zid) in tokens
    expected = {
        f'@/{zid}/@ros2_lv/MP/joint_states/sensor_msgs§msg§JointState/'
        f':1:0:0,100:typehash={HASHES["sensor_msgs/msg/JointState"]};',
        f'@/{zid}/@ros2_lv/MP/rover§odom/nav_msgs§msg§Odometry/'
        f':1:0:0,100:typehash={HASHES["nav_msgs/msg/Odometry"]};',
        f'@/{zid}/@ros2_lv/MP/probe§wrench/geometry_msgs§msg§WrenchStamped/'
        f':1:0:0,100:typehash={HASHES["geometry_msgs/msg/WrenchStamped"]};',
    }
    assert expected <= tokens
    for token in expected:
        a = parse_route_token(token)
        assert a is not None
        assert token == route_token('MP', zid, a.key, a.ros_type, QosKey('reliable', 'volatile', 'keep_last',
                                                                         100, HASHES[a.ros_type]))
    # the rosbags typestore computes the same RIHS01 hashes as the ROS graph
    typestore = get_typestore(Stores.ROS2_JAZZY)
    assert all(typestore.hash_rihs01(t) == h for t, h in HASHES.items())


def test_telemetry_cli_decodes_the_same_values(run):
    out, err = run['telemetry']
    assert run['telemetry_rc'] == 0, err
    lines = [json.loads(line) for line in out.splitlines()]
    assert len(lines) >= 5
    for line in lines:
        assert line['topic'] == '/joint_states' and line['type'] == 'sensor_msgs/msg/JointState'
        seq = int(line['msg']['position'][0])
        assert_same(line['msg'], fields('/joint_states', seq))
    assert 'route: /joint_states [sensor_msgs/msg/JointState]' in err
