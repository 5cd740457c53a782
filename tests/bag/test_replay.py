"""Replay: topic selection (always with the clock), QoS from the recorded profile, /clock bytes, names
re-rooted under ``--namespace``; and a namespaced replay through real ROS processes."""
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from piperack.bag.recorder import TYPESTORE, BagRecorder, qos_profile
from piperack.bag.replay import clock_bytes, published_names, publisher_qos, rerooted, selected
from piperack.cli.main import main as piperack

SAMPLE = Path(__file__).resolve().parents[2] / 'bags' / 'samples' / 'case2_excerpt'


def test_selection_keeps_clock_and_matches_whole_names():
    assert selected('/mpc/status', [])
    assert selected('/clock', ['/mpc/.*'])
    assert selected('/mpc/status', ['/mpc/.*']) and not selected('/arm/status', ['/mpc/.*'])
    assert not selected('/mpc/status_extra', ['/mpc/status'])
    assert selected('/rover1/clock', ['/rover1/mpc/.*'], clock='/rover1/clock')


def test_qos_follows_the_recorded_profile():
    latched = publisher_qos([qos_profile(history=1, depth=1, reliability=1, durability=1)])
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 1
    best_effort = publisher_qos([qos_profile(history=1, depth=5, reliability=2, durability=2)])
    assert best_effort.reliability == ReliabilityPolicy.BEST_EFFORT
    assert publisher_qos([]).reliability == ReliabilityPolicy.RELIABLE


def test_clock_bytes_decode_to_the_stamp():
    clock = TYPESTORE.deserialize_cdr(clock_bytes(3_250_000_000), 'rosgraph_msgs/msg/Clock').clock
    assert (clock.sec, clock.nanosec) == (3, 250_000_000)


def test_rerooting_replaces_the_recorded_namespace():
    assert rerooted('/rover1/plant/truth', '/rover1', '/rover2') == '/rover2/plant/truth'
    assert rerooted('/rover1/clock', '/rover1', '/') == '/clock'
    assert rerooted('/plant/truth', '', '/rover1') == '/rover1/plant/truth'
    assert rerooted('/tf', '/rover1', '/rover2') == '/rover2/tf'          # outside the recorded namespace
    assert rerooted('/rover1/plant/truth', '/rover1', None) == '/rover1/plant/truth'


def test_published_names_check_the_namespace_and_clashes():
    assert published_names(['/a/clock', '/a/plant/truth'], '/a', 'site/b') == {
        '/a/clock': '/site/b/clock', '/a/plant/truth': '/site/b/plant/truth'}
    with pytest.raises(ValueError, match="namespace '9robot'"):
        published_names(['/plant/truth'], '', '9robot')
    with pytest.raises(ValueError, match='/a/x and /x would both be replayed as /b/x'):
        published_names(['/a/x', '/x'], '/a', '/b')


def test_a_malformed_namespace_fails_before_ros_starts(capsys):
    assert piperack(['replay', str(SAMPLE), '--namespace', 'rover 2']) == 2
    assert "piperack replay: --namespace: namespace 'rover 2'" in capsys.readouterr().err


def _bag_under(src: Path, out: Path, namespace: str) -> Path:
    """A copy of bag ``src`` (recorded at the root) as a run under ``namespace`` records it."""
    from rosbags.highlevel import AnyReader
    with AnyReader([src], default_typestore=TYPESTORE) as reader, \
            BagRecorder(out, record_wall_clock=False) as rec:
        for conn in reader.connections:
            rec.add_topic(namespace + conn.topic, conn.msgtype, conn.ext.offered_qos_profiles)
        for conn, stamp, raw in reader.messages():
            rec.write(namespace + conn.topic, bytes(raw), stamp_ns=stamp)
    return out


def _recorded(bag: Path) -> Counter:
    """Messages per topic, the recorder's own /diagnostics left out."""
    from rosbags.highlevel import AnyReader
    counts: Counter = Counter()
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic.endswith('/diagnostics'):
                statuses = reader.deserialize(raw, conn.msgtype).status
                if any(s.name.endswith('recorder_node') for s in statuses):
                    continue
            counts[conn.topic] += 1
    return counts


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_replay_under_a_namespace_rerecorded_under_it(tmp_path):
    """A bag recorded under /rover1, replayed with --namespace rover2, recorded by a recorder running under
    /rover2: every topic and message of the bag, each under /rover2, and nothing else published."""
    # 86: no other test's domain (the benches' range); above 101 Fast DDS's ports enter the ephemeral range
    env = dict(os.environ, ROS_DOMAIN_ID='86', PYTHONUNBUFFERED='1')
    rover1 = _bag_under(SAMPLE, tmp_path / 'rover1', '/rover1')
    rerecorded = tmp_path / 'rerecorded'
    with (tmp_path / 'recorder.log').open('w') as log:
        recorder = subprocess.Popen([sys.executable, '-m', 'piperack.nodes.recorder_node', '--ros-args',
                                     '-r', '__ns:=/rover2', '-p', f'bag_path:={rerecorded}',
                                     '-p', 'discovery_period_s:=0.2', '-p', 'viewer:=false'],
                                    env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        replay = subprocess.run([sys.executable, '-m', 'piperack.cli.main', 'replay', str(rover1), '--namespace',
                                 'rover2', '--rate', '4', '--subscribers', '1', '--wait', '0.5'],
                                env=env, capture_output=True, text=True, timeout=60)
        assert replay.returncode == 0, replay.stdout + replay.stderr
        time.sleep(0.5)  # the last samples in flight
        recorder.send_signal(signal.SIGTERM)
        assert recorder.wait(timeout=15) == 0, (tmp_path / 'recorder.log').read_text()
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait(timeout=10)
    expected = Counter({'/rover2' + t: n for t, n in _recorded(SAMPLE).items()})
    sent = dict(line.rsplit(': ', 1) for line in replay.stdout.splitlines())
    assert {t: int(n) for t, n in sent.items()} == expected
    assert _recorded(rerecorded) == expected
