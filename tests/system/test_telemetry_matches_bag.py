"""During a running scenario, a remote Zenoh client decodes the same values as the recorded bag
(the Zenoh bridge's end-to-end check): Case 1 with the bridge and the recorder, `piperack telemetry --json`
as a separate process, every telemetry sample of /joint_states, /rover/odom and /probe/wrench found in
the bag by its header stamp with identical values."""
from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from piperack.bridge.telemetry import to_plain

from system_helpers import ROOT, command, scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TOPICS = ('/joint_states', '/rover/odom', '/probe/wrench')


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def stamp(msg: dict) -> tuple[int, int]:
    return msg['header']['stamp']['sec'], msg['header']['stamp']['nanosec']


def test_telemetry_decodes_what_the_bag_recorded(tmp_path):
    port = free_port()
    endpoint = f'tcp/127.0.0.1:{port}'
    run = subprocess.Popen(command(scenario('case1_stabilization.yaml'), tmp_path / 'run', 19, '--duration', '8',
                                   '--bridge', '--bag-dir', str(tmp_path / 'bags'), '--quiet',
                                   '--set', f"zenoh_bridge_node.bridge.listen=['{endpoint}']"),
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and run.poll() is None:
        with socket.socket() as s:
            if s.connect_ex(('127.0.0.1', port)) == 0:
                break
        time.sleep(0.1)
    sink = (tmp_path / 'telemetry.jsonl').open('w')  # a file, not a pipe: nothing blocks the client
    telemetry = subprocess.Popen([sys.executable, '-m', 'piperack.cli.main', 'telemetry', '--connect', endpoint,
                                  *[a for t in TOPICS for a in ('--topic', t)], '--json', '--timeout', '150'],
                                 cwd=ROOT, stdout=sink, stderr=subprocess.DEVNULL, text=True)
    try:
        out, _ = run.communicate(timeout=300)
    finally:
        telemetry.terminate()
        telemetry.wait(timeout=30)
        sink.close()
    lines = (tmp_path / 'telemetry.jsonl').read_text()
    assert run.returncode == 0, out
    samples = [json.loads(line) for line in lines.splitlines() if line.strip()]
    by_topic = {t: [s['msg'] for s in samples if s['topic'] == t] for t in TOPICS}
    assert all(len(v) >= 50 for v in by_topic.values()), {t: len(v) for t, v in by_topic.items()}

    bag = next((tmp_path / 'bags').iterdir())
    store = get_typestore(Stores.ROS2_JAZZY)
    recorded: dict[str, dict[tuple[int, int], dict]] = {t: {} for t in TOPICS}
    with AnyReader([bag], default_typestore=store) as reader:
        wanted = [c for c in reader.connections if c.topic in TOPICS]
        for conn, _, raw in reader.messages(connections=wanted):
            msg = to_plain(reader.deserialize(raw, conn.msgtype))
            recorded[conn.topic][stamp(msg)] = msg
    for topic, msgs in by_topic.items():
        matched = [m for m in msgs if stamp(m) in recorded[topic]]
        # The plant re-sends the step-0 state until the controllers answer; every other stamp is unique.
        assert len(matched) >= len(msgs) - 1, f'{topic}: {len(msgs) - len(matched)} telemetry samples not in the bag'
        for m in matched:
            assert m == recorded[topic][stamp(m)], f'{topic} at {stamp(m)} differs from the bag'
    print({t: len(v) for t, v in by_topic.items()}, 'telemetry samples, identical to the bag')
