"""Benchmark of the Zenoh bridge: a 1 kHz sensor_msgs/JointState stream (26 joints) for 10 s.

Two runs with the same message content, each a separate publisher process and a Zenoh client here:

* **bridged** — synthetic rclpy publisher -> DDS -> zenoh_bridge_node -> Zenoh -> client;
* **direct** — a Zenoh publisher process putting the same CDR messages straight to the client.

Writer and bridge reader are RELIABLE, KEEP_LAST 100 and 1000 (0.1 s and 1 s at 1 kHz).
Latency = client receive time - header.stamp (the publisher's wall clock at publication; one machine,
one clock) [ms], median / p99 / max, and the bridged/direct ratios.  Loss is counted: every sequence
number must arrive exactly once.

A third row, **fleet**, is the bridge's CPU per robot step: N robots, each a replay of the sample bag
(``bags/samples/case2_excerpt``, 8 s) at rate 1 in a ROS domain of its own with its own bridge
(``namespace: /rover<k>``, client mode) to one ``piperack zenoh-router``, and one Zenoh subscriber on
``*/**`` taking everything.  Per bridge: its process CPU (utime + stime of /proc/<pid>/stat) from the
first sample of its robot at the subscriber to the end of the stream, divided by the robot control
steps in between (one step = 10 ms of sim time = one /plant/truth, 100 per s) [ms/step]; and per topic
the samples the subscriber received against those the replay published (the bridge's own
/diagnostics statuses, forwarded beside the bag's, are not counted).

Usage: ``python -m piperack.bench.bridge_bench [--quick] [--robots N] [--out F]``.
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

from piperack import interface
from piperack.bench.timing import bench_parser, emit
from piperack.bridge.session import open_session, session_config
from piperack.bridge.synthetic import fields
from piperack.resources import share_dir
from piperack.runtime.dds import local_dds_environment
from piperack.runtime.procfs import process_cpu_s

RATE_HZ = 1000.0
TOPIC = '/joint_states'
TYPE = 'sensor_msgs/msg/JointState'
# KEEP_LAST depths sized for 1 kHz on shared cores: 0.1 s of writer history, 1 s of bridge reader history
WRITER_DEPTH = 100
READER_DEPTH = 1000
# Fleet row: robots of the full and the --quick run, their first ROS domain, the robot control step topic.
# Domains stay below 102: above, Fast DDS's ports (7400 + 250 * domain + ...) fall in Linux's ephemeral
# range (32768-60999), where any socket of the machine may already hold them.
FLEET_ROBOTS, FLEET_ROBOTS_QUICK = 3, 2
FLEET_FIRST_DOMAIN = 85
STEP_TOPIC = '/plant/truth'
BRIDGE_NODE = 'zenoh_bridge_node'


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
    domain = os.environ.get('ROS_DOMAIN_ID') or str(40 + os.getpid() % 21)  # the bridge tests' domains
    return dict(os.environ, **local_dds_environment(), ROS_DOMAIN_ID=domain, PYTHONUNBUFFERED='1')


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


class FleetReceiver:
    """Counts samples per key; a /diagnostics sample carrying the bridge's own statuses is kept apart
    (the latest per robot: its route counters) instead of counted."""

    def __init__(self) -> None:
        self.counts: dict[str, int] = {}
        self.bridge_diagnostics: dict[str, bytes] = {}
        self.lock = threading.Lock()
        self.typestore = get_typestore(Stores.ROS2_JAZZY)

    def __call__(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        robot, _, name = key.partition('/')
        if name == interface.DIAGNOSTICS:
            payload = sample.payload.to_bytes()
            msg = self.typestore.deserialize_cdr(payload, 'diagnostic_msgs/msg/DiagnosticArray')
            if any(status.name.startswith(BRIDGE_NODE) for status in msg.status):
                with self.lock:
                    self.bridge_diagnostics[robot] = payload
                return
        with self.lock:
            self.counts[key] = self.counts.get(key, 0) + 1

    def of(self, robot: str) -> dict[str, int]:
        """Samples received per ROS topic of ``robot``."""
        with self.lock:
            return {'/' + k.partition('/')[2]: n for k, n in self.counts.items() if k.partition('/')[0] == robot}

    def dropped(self, robot: str) -> int | None:
        """Samples the robot's bridge dropped, all routes (its latest diagnostics; None before any)."""
        with self.lock:
            payload = self.bridge_diagnostics.get(robot)
        if payload is None:
            return None
        msg = self.typestore.deserialize_cdr(payload, 'diagnostic_msgs/msg/DiagnosticArray')
        return sum(int(kv.value) for status in msg.status if status.name == BRIDGE_NODE  # the bridge's own status
                   for kv in status.values if kv.key == 'dropped')


def _replay_report(out: str) -> dict[str, int]:
    """The ``<topic>: <count>`` lines ``piperack replay`` prints at its end."""
    return {topic: int(n) for topic, _, n in (line.rpartition(': ') for line in out.splitlines()) if topic}


def run_fleet(robots: int, workdir: Path, first_domain: int = FLEET_FIRST_DOMAIN,
              bag: Path | None = None) -> dict[str, Any]:
    """The fleet row (module docstring): ``robots`` replays of ``bag`` (the sample bag) in ROS domains
    ``first_domain`` ... ``first_domain + robots - 1``, each bridged as ``rover<k>`` to one router."""
    bag = bag or share_dir() / 'bags' / 'samples' / 'case2_excerpt'
    endpoint = f'tcp/127.0.0.1:{_free_port()}'
    names = [f'rover{k + 1}' for k in range(robots)]
    envs = {r: dict(_ros_env(), ROS_DOMAIN_ID=str(first_domain + k)) for k, r in enumerate(names)}
    receiver = FleetReceiver()
    with ExitStack() as stack:
        router = _start(stack, [sys.executable, '-m', 'piperack.cli.main', 'zenoh-router', '--listen', endpoint],
                        dict(os.environ), workdir / 'router.err')
        if router.stdout is None or 'listening' not in router.stdout.readline():
            raise RuntimeError(f'zenoh-router did not start: {(workdir / "router.err").read_text()}')
        session = _client(endpoint)
        stack.callback(session.close)
        session.declare_subscriber('*/**', receiver)
        bridges = {}
        for r in names:
            params = workdir / f'bridge_{r}.yaml'
            params.write_text(yaml.safe_dump({'zenoh_bridge_node': {'ros__parameters': {'bridge': {
                'mode': 'client', 'listen': [], 'connect': [endpoint], 'namespace': f'/{r}'}}}}))
            bridges[r] = _start(stack, [sys.executable, '-m', 'piperack.nodes.zenoh_bridge_node', '--ros-args',
                                        '--params-file', str(params)], envs[r], workdir / f'bridge_{r}.err')
        if not _wait(lambda: all(receiver.dropped(r) is not None for r in names), 60):
            raise TimeoutError(f'not every bridge reached the router in 60 s; logs in {workdir}')
        # Each replay starts once its bridge reads every topic (one matched subscriber each).
        replays = {r: _start(stack, [sys.executable, '-m', 'piperack.cli.main', 'replay', str(bag), '--rate', '1',
                                     '--subscribers', '1', '--wait', '0.5', '--linger', '0.2'],
                             envs[r], workdir / f'replay_{r}.err') for r in names}
        start: dict[str, tuple[float, int]] = {}   # robot -> (bridge CPU [s], steps received) at its first sample
        while any(p.poll() is None for p in replays.values()):
            for r in names:
                received = receiver.of(r)
                if r not in start and received:
                    start[r] = (process_cpu_s(bridges[r].pid), received.get(STEP_TOPIC, 0))
            if any(p.poll() is not None for p in bridges.values()):
                raise RuntimeError(f'a bridge exited; logs in {workdir}')
            time.sleep(0.05)
        failed = [r for r, p in replays.items() if p.returncode != 0]
        if failed:
            raise RuntimeError(f'the replay of {", ".join(failed)} failed; logs in {workdir}')
        if len(start) < robots:
            raise RuntimeError(f'no sample of {", ".join(r for r in names if r not in start)} received; logs in '
                               f'{workdir}')
        published = {r: _replay_report(p.communicate(timeout=10)[0]) for r, p in replays.items()}
        # The last samples in flight: what is still missing after 5 s is lost.
        _wait(lambda: all(sum(receiver.of(r).values()) >= sum(published[r].values()) for r in names), 5)
        rows = []
        for r in names:
            cpu0, steps0 = start[r]
            received = receiver.of(r)
            steps = received.get(STEP_TOPIC, 0) - steps0
            cpu = process_cpu_s(bridges[r].pid) - cpu0
            rows.append({'robot': r, 'ros_domain': int(envs[r]['ROS_DOMAIN_ID']),
                         'published': published[r], 'received': received,
                         'published_total': sum(published[r].values()), 'received_total': sum(received.values()),
                         'lost': sum(max(0, n - received.get(t, 0)) for t, n in published[r].items()),
                         'unexpected': {t: n for t, n in received.items() if t not in published[r]},
                         'bridge_dropped': receiver.dropped(r), 'steps': steps, 'bridge_cpu_s': cpu,
                         'bridge_cpu_ms_per_step': cpu * 1e3 / steps if steps > 0 else float('nan')})
    per_step = [row['bridge_cpu_ms_per_step'] for row in rows]
    return {'robots': robots, 'bag': str(bag), 'rate': 1.0, 'step_topic': STEP_TOPIC, 'per_robot': rows,
            'published_total': sum(row['published_total'] for row in rows),
            'received_total': sum(row['received_total'] for row in rows),
            'bridge_cpu_ms_per_step': {'mean': float(np.mean(per_step)), 'max': float(np.max(per_step))}}


def _wait(predicate: Any, timeout: float) -> bool:
    """Poll ``predicate`` every 50 ms until it is true (True) or ``timeout`` [s] has passed (False)."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def run(quick: bool, robots: int | None = None) -> dict[str, Any]:
    """Bridged 1 kHz x 10 s (always: the zero-loss requirement), direct 3 s (quick) or 10 s, and the
    fleet row of ``robots`` (default 2 quick, 3 otherwise; 0: none)."""
    robots = (FLEET_ROBOTS_QUICK if quick else FLEET_ROBOTS) if robots is None else robots
    with tempfile.TemporaryDirectory(prefix='bridge_bench_') as tmp:
        bridged = run_bridged(10.0, Path(tmp))
        direct = run_direct(3.0 if quick else 10.0, Path(tmp))
        fleet = run_fleet(robots, Path(tmp)) if robots else None
    ratio = {k: bridged['latency_ms'][k] / direct['latency_ms'][k] for k in ('median', 'p99')}
    return {'rate_hz': RATE_HZ, 'message': f'{TYPE} (26 joints)', 'writer_depth': WRITER_DEPTH,
            'bridge_reader_depth': READER_DEPTH, 'bridged': bridged, 'direct': direct,
            'latency_ratio_bridged_over_direct': ratio, 'fleet': fleet}


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser('piperack.bench.bridge_bench', __doc__)
    parser.add_argument('--direct-publisher', metavar='ENDPOINT', help=argparse.SUPPRESS)
    parser.add_argument('--duration', type=float, default=10.0, help=argparse.SUPPRESS)
    parser.add_argument('--robots', type=int, metavar='N',
                        help=f'robots of the fleet row (default {FLEET_ROBOTS}, --quick {FLEET_ROBOTS_QUICK}; 0: '
                        f'no fleet row), in ROS domains {FLEET_FIRST_DOMAIN}...')
    args = parser.parse_args(argv)
    if args.direct_publisher:
        return direct_publisher(args.direct_publisher, args.duration)
    if args.robots is not None and args.robots < 0:
        parser.error(f'--robots: must be 0 or more, not {args.robots}')
    return emit(run(args.quick, args.robots), args.out)


if __name__ == '__main__':
    sys.exit(main())
