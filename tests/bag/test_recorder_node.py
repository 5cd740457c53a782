"""recorder_node and replay as real ROS 2 processes over DDS (each test its own ROS domain).

- zero drops at the contract's rates: 100 Hz on 11 topics for 3 s, every message in the bag;
- SIGKILL mid-run leaves a bag both readers open, missing less than 1 s at its end;
- replay of the sample bag re-recorded by the recorder gives the sample's counts; SIGTERM closes it;
- beside them the recorder writes the viewer's topics (piperack.bag.viewer): one /tf per step.
"""
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / 'bags' / 'samples' / 'case2_excerpt'
# Written by the recorder itself.
VIEWER = ('/robot_description', '/tf_static', '/tf', '/rack/markers', '/rack/probe_force')


class Processes:
    """Started processes, each with its log file; all killed at the end of the test."""

    def __init__(self, tmp_path: Path, domain: int) -> None:
        self.tmp = tmp_path
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
        self.procs: list[subprocess.Popen] = []

    def start(self, name: str, *args: str) -> subprocess.Popen:
        log = open(self.tmp / f'{name}.log', 'w')
        proc = subprocess.Popen([sys.executable, *args], env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                cwd=ROOT)
        self.procs.append(proc)
        return proc

    def log(self, name: str) -> str:
        return (self.tmp / f'{name}.log').read_text()

    def cleanup(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)


@pytest.fixture
def procs(request, tmp_path):
    p = Processes(tmp_path, request.param)
    yield p
    p.cleanup()


def start_recorder(procs: Processes, bag: Path) -> subprocess.Popen:
    return procs.start('recorder', '-m', 'piperack.nodes.recorder_node', '--ros-args',
                       '-p', f'bag_path:={bag}', '-p', 'discovery_period_s:=0.2')


def run_publisher(procs: Processes, duration: float, timeout: float = 40.0) -> dict:
    report = procs.tmp / 'sent.json'
    pub = procs.start('publisher', '-m', 'piperack.bag.synthetic_publisher', '--duration', str(duration),
                      '--speed', '1', '--every', '1', '--report', str(report))
    assert pub.wait(timeout=timeout) == 0, procs.log('publisher')
    return json.loads(report.read_text())


def bag_counts(bag: Path, viewer: bool = False) -> Counter:
    """Messages per topic: the recorded ones, or (``viewer``) the viewer's the recorder made."""
    counts = Counter()
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            if (conn.topic in VIEWER) != viewer:
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == '/diagnostics':  # the recorder's own diagnostics are recorded too
                counts['/diagnostics'] += sum(s.name != 'recorder_node' for s in msg.status)
            else:
                counts[conn.topic] += 1
    return counts


def parameter_events(bag: Path) -> list:
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == '/parameter_events']
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections)] if connections else []


def custom_data(bag: Path) -> dict:
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']['custom_data']


@pytest.mark.parametrize('procs', [61], indirect=True)
def test_records_every_message_at_contract_rates(procs, mcap_counts):
    bag = procs.tmp / 'bag'
    recorder = start_recorder(procs, bag)
    sent = run_publisher(procs, duration=3.0)
    assert sum(sent['counts'].values()) > 3000
    time.sleep(0.5)
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(timeout=15) == 0, procs.log('recorder')
    counts = bag_counts(bag)
    # The publisher's declarations at its start (rcl's /parameter_events, volatile) are in the bag only
    # when the recorder had matched it already: a discovery race, so they are checked apart.
    events = counts.pop('/parameter_events', 0)
    assert counts == Counter(sent['counts'])
    assert events == len(parameter_events(bag)) and all(
        e.node == '/synthetic_publisher' and not e.changed_parameters for e in parameter_events(bag))
    assert custom_data(bag)['messages_lost'] == '0'
    assert json.loads(custom_data(bag)['sequence_gaps']) == {}
    raw_counts = mcap_counts(bag / 'bag.mcap')
    assert raw_counts - Counter({t: raw_counts[t] for t in ('/diagnostics', '/parameter_events', *VIEWER)}) == \
        Counter(sent['counts']) - Counter({'/diagnostics': sent['counts']['/diagnostics']})
    viewer = bag_counts(bag, viewer=True)
    assert viewer['/tf'] == sent['counts']['/joint_states']
    assert viewer['/rack/probe_force'] == sent['counts']['/probe/wrench']
    assert viewer['/rack/markers'] == 1 + sent['counts']['/planner/path']   # the pipes, then with the path
    assert viewer['/robot_description'] == viewer['/tf_static'] == 1


@pytest.mark.parametrize('procs', [62], indirect=True)
def test_sigkill_loses_less_than_one_second(procs, mcap_counts):
    bag = procs.tmp / 'bag'
    recorder = start_recorder(procs, bag)
    report = procs.tmp / 'sent.json'
    pub = procs.start('publisher', '-m', 'piperack.bag.synthetic_publisher', '--duration', '5',
                      '--speed', '1', '--every', '1', '--report', str(report))
    deadline = time.monotonic() + 30
    while not (bag / 'metadata.yaml').exists() or 'recording /clock' not in procs.log('recorder'):
        assert time.monotonic() < deadline and recorder.poll() is None, procs.log('recorder')
        time.sleep(0.05)
    time.sleep(3.0)
    killed_at = time.time_ns()
    recorder.kill()
    recorder.wait(timeout=10)
    assert pub.wait(timeout=30) == 0, procs.log('publisher')
    clock_wall = json.loads(report.read_text())['clock_wall_ns']
    sim_at_kill = max(s for s, w in clock_wall if w <= killed_at)
    with AnyReader([bag]) as reader:
        clocks = [reader.deserialize(raw, c.msgtype).clock for c, _, raw in reader.messages()
                  if c.topic == '/clock']
    last = max(c.sec * 10 ** 9 + c.nanosec for c in clocks)
    assert 0 <= sim_at_kill - last < 1_000_000_000, (sim_at_kill, last)
    assert len(clocks) > 150  # the bag holds the run up to its last checkpoint, not just its start
    assert mcap_counts(bag / 'bag.mcap')['/clock'] == len(clocks)


@pytest.mark.parametrize('procs', [63], indirect=True)
def test_replayed_sample_rerecorded_matches_and_sigterm_closes(procs):
    bag = procs.tmp / 'bag'
    recorder = start_recorder(procs, bag)
    # The replay starts once the recorder is subscribed to every topic (a fixed wait lost the first
    # samples whenever discovery took longer on a loaded machine).
    replay = procs.start('replay', '-m', 'piperack.cli.main', 'replay', str(SAMPLE), '--rate', '4',
                         '--subscribers', '1', '--wait', '0.5')
    assert replay.wait(timeout=40) == 0, procs.log('replay')
    time.sleep(0.5)
    recorder.send_signal(signal.SIGTERM)
    assert recorder.wait(timeout=15) == 0, procs.log('recorder')
    assert 'closed' in procs.log('recorder')
    assert bag_counts(bag) == bag_counts(SAMPLE)
