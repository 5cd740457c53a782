"""Benchmark of the Zenoh bridge: a 1 kHz sensor_msgs/JointState stream (26 joints) for 10 s.

Two runs with the same message content, each a separate publisher process and a Zenoh client here:

* **bridged** — synthetic rclpy publisher -> DDS -> zenoh_bridge_node -> Zenoh -> client;
* **direct** — a Zenoh publisher process putting the same CDR messages straight to the client.

Writer and bridge reader are RELIABLE, KEEP_LAST 100 and 1000 (0.1 s and 1 s at 1 kHz).
Latency = client receive time - header.stamp (the publisher's wall clock at publication; one machine,
one clock) [ms], median / p99 / max, and the bridged/direct ratios.  Loss is counted: every sequence
number must arrive exactly once.  Usage: ``python -m piperack.bench.bridge_bench [--quick] [--out F]``.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import yaml
import zenoh
from rosbags.typesys import Stores, get_typestore

from piperack.bench.timing import bench_parser, emit
from piperack.bridge.session import open_session, session_config
from piperack.bridge.synthetic import fields

RATE_HZ = 1000.0
TOPIC = '/joint_states'
TYPE = 'sensor_msgs/msg/JointState'
# KEEP_LAST depths sized for 1 kHz on shared cores: 0.1 s of writer history, 1 s of bridge reader history
WRITER_DEPTH = 100
READER_DEPTH = 1000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _start(stack: ExitStack, args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[str]:
    proc = subprocess.Popen(args, env=env, text=True, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=log.open('w'))

    def stop() -> None:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
    stack.callback(stop)
    return proc


def _client(endpoint: str, timeout: float = 20.0) -> zenoh.Session:
    deadline = time.monotonic() + timeout
    while True:
        try:
            return open_session(session_config('client', (), (endpoint,), connect_timeout=1.0))
        except ValueError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


class Receiver:
    """Keeps (receive time [ns], payload) per sample; decoding happens after the run."""

    def __init__(self) -> None:
        self.samples: list[tuple[int, bytes]] = []
        self.lock = threading.Lock()

    def __call__(self, sample: zenoh.Sample) -> None:
        now = time.time_ns()
        with self.lock:
            self.samples.append((now, sample.payload.to_bytes()))

    def summary(self, published: int) -> dict[str, Any]:
        typestore = get_typestore(Stores.ROS2_JAZZY)
        seqs, latency_ms = [], []
        with self.lock:
            samples = list(self.samples)
        for received_ns, payload in samples:
            msg = typestore.deserialize_cdr(payload, TYPE)
            seqs.append(int(msg.position[0]))
            latency_ms.append((received_ns - (msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)) * 1e-6)
        unique = set(seqs)
        lat = np.asarray(latency_ms) if latency_ms else np.full(1, np.nan)
        return {'published': published, 'received': len(seqs), 'lost': len(set(range(published)) - unique),
                'duplicates': len(seqs) - len(unique), 'in_order': seqs == sorted(seqs),
                'payload_bytes': len(samples[0][1]) if samples else 0,
                'latency_ms': {'median': float(np.median(lat)), 'p99': float(np.percentile(lat, 99)),
                               'max': float(lat.max())}}


def _ros_env() -> dict[str, str]:
    domain = os.environ.get('ROS_DOMAIN_ID') or str(30 + os.getpid() % 31)
    return dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')


def run_bridged(duration: float, workdir: Path) -> dict[str, Any]:
    endpoint = f'tcp/127.0.0.1:{_free_port()}'
    params = workdir / 'bridge.yaml'
    params.write_text(yaml.safe_dump({'zenoh_bridge_node': {'ros__parameters': {'bridge': {
        'listen': [endpoint], 'allow': [TOPIC, '/diagnostics'], 'subscription_depth': READER_DEPTH}}}}))
    env = _ros_env()
    receiver = Receiver()
    diagnostics: list[bytes] = []
    with ExitStack() as stack:
        _start(stack, [sys.executable, '-m', 'piperack.nodes.zenoh_bridge_node', '--ros-args', '--params-file',
                       str(params)], env, workdir / 'bridge.err')
        session = _client(endpoint)
        stack.callback(session.close)
        session.declare_subscriber(TOPIC[1:], receiver)
        session.declare_subscriber('diagnostics', lambda s: diagnostics.append(s.payload.to_bytes()))
        publisher = _start(stack, [sys.executable, '-m', 'piperack.bridge.synthetic', '--rate',
                                   f'{TOPIC}={RATE_HZ:g}', '--duration', str(duration), '--wall-stamp',
                                   '--depth', str(WRITER_DEPTH)],
                           env, workdir / 'publisher.err')
        out, _ = publisher.communicate(timeout=duration + 60)
        report = json.loads(out.strip().splitlines()[-1])
        published = report['published'][TOPIC]
        deadline = time.monotonic() + 10
        while len(receiver.samples) < published and time.monotonic() < deadline:
            time.sleep(0.05)
        deadline = time.monotonic() + 5  # final counters: all received samples forwarded or dropped
        while time.monotonic() < deadline:
            counters = _bridge_counters(diagnostics)
            if counters.get('received') == published and (
                    counters['forwarded'] + counters['dropped'] + counters['downsampled'] == published):
                break
            time.sleep(0.1)
        result = receiver.summary(published)
        result['publisher_elapsed_s'] = report['elapsed_s']
        result['bridge_counters'] = _bridge_counters(diagnostics)
    return result


def _bridge_counters(diagnostics: list[bytes]) -> dict[str, int]:
    if not diagnostics:
        return {}
    msg = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(diagnostics[-1], 'diagnostic_msgs/msg/DiagnosticArray')
    for status in msg.status:
        if status.name.endswith(f': {TOPIC}'):
            return {kv.key: int(kv.value) for kv in status.values if kv.value.isdigit()}
    return {}


def run_direct(duration: float, workdir: Path) -> dict[str, Any]:
    endpoint = f'tcp/127.0.0.1:{_free_port()}'
    receiver = Receiver()
    with ExitStack() as stack:
        publisher = _start(stack, [sys.executable, '-m', 'piperack.bench.bridge_bench', '--direct-publisher',
                                   endpoint, '--duration', str(duration)], dict(os.environ), workdir / 'direct.err')
        session = _client(endpoint)
        stack.callback(session.close)
        session.declare_subscriber(TOPIC[1:], receiver)
        out, _ = publisher.communicate(timeout=duration + 60)
        published = json.loads(out.strip().splitlines()[-1])['published']
        time.sleep(0.5)
        return receiver.summary(published)


def direct_publisher(endpoint: str, duration: float) -> int:
    """Put JointState CDR (rosbags-serialised, wall-clock stamp) at RATE_HZ once a subscriber matches."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    types = typestore.types
    session = open_session(session_config('peer', (endpoint,)))
    publisher = session.declare_publisher(TOPIC[1:], encoding=zenoh.Encoding.APPLICATION_CDR)
    deadline = time.monotonic() + 20
    while not publisher.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.2)
    count, start = 0, time.monotonic()
    while count / RATE_HZ < duration:
        due = start + count / RATE_HZ
        now = time.monotonic()
        if due > now:
            time.sleep(due - now)
        f = fields(TOPIC, count)
        sec, nanosec = divmod(time.time_ns(), 10**9)
        msg = types[TYPE](header=types['std_msgs/msg/Header'](stamp=types['builtin_interfaces/msg/Time'](
            sec=sec, nanosec=nanosec), frame_id=f['header']['frame_id']), name=f['name'],
            position=np.array(f['position']), velocity=np.array(f['velocity']), effort=np.array(f['effort']))
        publisher.put(bytes(typestore.serialize_cdr(msg, TYPE)))
        count += 1
    time.sleep(0.5)
    print(json.dumps({'published': count}), flush=True)
    session.close()
    return 0


def run(quick: bool) -> dict[str, Any]:
    """Bridged 1 kHz x 10 s (always: the zero-loss requirement) and direct 3 s (quick) or 10 s."""
    with tempfile.TemporaryDirectory(prefix='bridge_bench_') as tmp:
        bridged = run_bridged(10.0, Path(tmp))
        direct = run_direct(3.0 if quick else 10.0, Path(tmp))
    ratio = {k: bridged['latency_ms'][k] / direct['latency_ms'][k] for k in ('median', 'p99')}
    return {'rate_hz': RATE_HZ, 'message': f'{TYPE} (26 joints)', 'writer_depth': WRITER_DEPTH,
            'bridge_reader_depth': READER_DEPTH, 'bridged': bridged, 'direct': direct,
            'latency_ratio_bridged_over_direct': ratio}


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser('piperack.bench.bridge_bench', __doc__)
    parser.add_argument('--direct-publisher', metavar='ENDPOINT', help=argparse.SUPPRESS)
    parser.add_argument('--duration', type=float, default=10.0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.direct_publisher:
        return direct_publisher(args.direct_publisher, args.duration)
    return emit(run(args.quick), args.out)


if __name__ == '__main__':
    sys.exit(main())
