"""A fleet over a thin link: three robots -> router A -> [2 Mbit/s, 80 ms, 1 % loss] -> router B -> monitor.

Each robot is a replay of bags/samples/case2_excerpt in a ROS domain of its own with its bridge
(config/fleet/thin_link_bridge.yaml, namespace /rover1..3), all on the robots' host; the monitor's host
runs the link relay (delay, loss), router B and a plain Zenoh monitor subscribing to every robot key
(tests/system/thin_link.py).  Asserted: every /diagnostics sample arrives within 1 s of its publication
(zenoh timestamps taken by the bridge on reception, and the header stamp of the bridge's own status,
one host clock), the downsampled series arrive, and for every route the bridge's final counters, read
remotely from its forwarded /diagnostics, explain every sample: published == received == forwarded +
downsampled + dropped, and what the monitor got == forwarded.  Needs root; else reported as not run.
"""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from thin_link import ADDRESSES, RATE, ThinLink, unavailable_reason

# exclusive: its claims are latency bounds on the wall clock (within 1 s), measured alone on the machine
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.exclusive, pytest.mark.timeout(240)]
ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
BAG = ROOT / 'bags' / 'samples' / 'case2_excerpt'
BRIDGE_CONFIG = ROOT / 'config' / 'fleet' / 'thin_link_bridge.yaml'
ROBOTS = ('rover1', 'rover2', 'rover3')
DOMAINS = {robot: 67 + i for i, robot in enumerate(ROBOTS)}  # 67..69 are this test's (below 102: ephemeral ports)
DELAY_S, LOSS, SEED = 0.08, 0.01, 7
ALARM_BOUND_S = 1.0  # the requirement: a robot's /diagnostics reaches the monitor within 1 s
STATUS = 'zenoh_bridge_node'


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.fixture
def link():
    reason = unavailable_reason()
    if reason:
        pytest.skip(f'not run: {reason}')
    topo = ThinLink.create(f'{os.getpid() % 10000}')
    yield topo
    topo.destroy()


def records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.startswith('{')]


def wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(0.2)


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def test_fleet_over_a_thin_link(link, tmp_path):
    procs: list[subprocess.Popen] = []

    def start(host: str, name: str, args: list[str], domain: int = 69) -> tuple[subprocess.Popen, Path]:
        out = tmp_path / f'{name}.out'
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                   PYTHONUNBUFFERED='1')
        proc = subprocess.Popen([*link.prefix(host), *args], cwd=ROOT, env=env, text=True, stdin=subprocess.DEVNULL,
                                stdout=out.open('w'), stderr=(tmp_path / f'{name}.err').open('w'))
        procs.append(proc)
        return proc, out

    router_b, relay_port, router_a = free_port(), free_port(), free_port()
    try:
        start('monitor', 'router_b', [PY, '-m', 'piperack.cli.main', 'zenoh-router',
                                      '--listen', f'tcp/127.0.0.1:{router_b}'])
        relay, relay_out = start('monitor', 'relay', [
            PY, str(ROOT / 'tests' / 'system' / 'link_relay.py'), '--listen', f'{ADDRESSES["monitor"]}:{relay_port}',
            '--target', f'127.0.0.1:{router_b}', '--delay', str(DELAY_S), '--loss', str(LOSS), '--seed', str(SEED)])
        monitor, monitor_out = start('monitor', 'monitor', [
            PY, str(ROOT / 'tests' / 'system' / 'thin_link.py'), '--connect', f'tcp/127.0.0.1:{router_b}', '*/**'])
        wait_for(lambda: any('ready' in r for r in records(monitor_out)), 60, 'the monitor')
        _, view_out = start('monitor', 'fleet_view', [
            PY, '-m', 'piperack.cli.main', 'telemetry', '--fleet', '--json', '--connect', f'tcp/127.0.0.1:{router_b}',
            '--stale-after', '1.0'])
        start('robots', 'router_a', [PY, '-m', 'piperack.cli.main', 'zenoh-router',
                                     '--listen', f'tcp/127.0.0.1:{router_a}',
                                     '--connect', f'tcp/{ADDRESSES["monitor"]}:{relay_port}'])
        for robot in ROBOTS:
            override = tmp_path / f'{robot}.yaml'
            override.write_text(yaml.safe_dump({'zenoh_bridge_node': {'ros__parameters': {'bridge': {
                'namespace': f'/{robot}', 'connect': [f'tcp/127.0.0.1:{router_a}']}}}}))
            start('robots', f'bridge_{robot}', [PY, '-m', 'piperack.nodes.zenoh_bridge_node', '--ros-args',
                                                '--params-file', str(BRIDGE_CONFIG), '--params-file', str(override)],
                  DOMAINS[robot])

        def bridges_seen() -> int:  # the bridges' own tokens, @/<zid>/@ros2_lv, seen across the link
            return len({r['token'] for r in records(monitor_out)
                        if 'token' in r and r['token'].endswith('/@ros2_lv') and 'PUT' in r['kind']})

        wait_for(lambda: bridges_seen() == len(ROBOTS), 90, 'the three bridges seen by the monitor')
        replays = {robot: start('robots', f'replay_{robot}', [
            PY, '-m', 'piperack.cli.main', 'replay', str(BAG), '--rate', '1', '--subscribers', '1'],
            DOMAINS[robot]) for robot in ROBOTS}
        published: dict[str, dict[str, int]] = {}
        for robot, (proc, out) in replays.items():
            assert proc.wait(timeout=90) == 0, (tmp_path / f'replay_{robot}.err').read_text()
            published[robot] = {t: int(n) for t, _, n in
                                (line.rpartition(': ') for line in out.read_text().splitlines() if ': ' in line)}

        def final() -> dict[str, dict[str, dict[str, int]]] | None:
            """Per robot, per route, the counters of the robot's last /diagnostics once they explain every
            published sample and the monitor holds every forwarded one; None until then."""
            got = records(monitor_out)
            result = {}
            for robot in ROBOTS:
                own = [r for r in got if r.get('key') == f'{robot}/diagnostics' and STATUS in r['statuses']]
                if not own:
                    return None
                last = own[-1]
                routes = {name.split(': ', 1)[1]: {k: int(v[k]) for k in
                                                   ('received', 'forwarded', 'downsampled', 'dropped')}
                          for name, v in last['statuses'].items() if name.startswith(f'{STATUS}: ')}
                if any(routes.get(t, {}).get('received') != n for t, n in published[robot].items()
                       if t != '/diagnostics'):
                    return None
                replayed_alarms = sum(1 for r in got if r.get('key') == f'{robot}/diagnostics'
                                      and STATUS not in r['statuses'])
                if replayed_alarms != published[robot]['/diagnostics']:
                    return None
                for topic, c in routes.items():  # everything forwarded before this status has arrived
                    delivered = sum(1 for r in got if r.get('key') == f'{robot}{topic}' and r['arr'] < last['arr'])
                    if delivered != c['forwarded']:
                        return None
                result[robot] = routes
            return result

        wait_for(lambda: final() is not None, 60, 'final counters explaining every sample')
        counters = final()
        assert counters is not None

        def view_rows(robot: str) -> list[dict]:
            return [r for r in records(view_out) if r.get('robot') == f'/{robot}' and 'state' in r]

        wait_for(lambda: all(view_rows(robot) and view_rows(robot)[-1]['samples']
                             == counters[robot]['/plant/truth']['forwarded'] for robot in ROBOTS), 30,
                 'the fleet view holding every forwarded ground truth')
        view = {robot: view_rows(robot) for robot in ROBOTS}
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
    relay_counts = json.loads(relay_out.read_text().strip().splitlines()[-1])
    robots_qdisc = ' '.join(link.qdisc('robots').split())
    got = records(monitor_out)

    # every published sample is explained by the bridge's counters; /diagnostics also carries the
    # bridge's own statuses, received back from ROS and forwarded like the replay's
    for robot in ROBOTS:
        for topic, c in counters[robot].items():
            assert c['received'] == c['forwarded'] + c['downsampled'] + c['dropped'], (robot, topic, c)
        for topic, n in published[robot].items():
            own = counters[robot]['/diagnostics']['received'] - n if topic == '/diagnostics' else 0
            assert counters[robot][topic]['received'] == n + own, (robot, topic)
    # latency of every robot's /diagnostics: reception by the bridge (zenoh timestamp) -> monitor, and
    # for the bridge's own status, its publication (header stamp) -> monitor
    alarms = [r for r in got if r.get('key', '').endswith('/diagnostics')]
    via_stamp = [r['arr'] - r['pub'] for r in alarms]
    via_header = [r['arr'] - r['stamp'] for r in alarms if STATUS in r['statuses']]
    truth = {robot: [r for r in got if r.get('key') == f'{robot}/plant/truth'] for robot in ROBOTS}
    truth_latency = [r['arr'] - r['pub'] for rs in truth.values() for r in rs]
    print(f'link: tbf {RATE} each way, relay delay {DELAY_S} s one way, loss {LOSS} '
          f'(seed {SEED}): relay {relay_counts}; robots-side qdisc: {robots_qdisc}')
    for name, values in (('/diagnostics, bridge reception -> monitor', via_stamp),
                         ('/diagnostics, bridge status publication -> monitor', via_header),
                         ('/plant/truth, bridge reception -> monitor', truth_latency)):
        print(f'{name}: n {len(values)}, median {percentile(values, 0.5):.3f} s, p95 {percentile(values, 0.95):.3f} s, '
              f'p99 {percentile(values, 0.99):.3f} s, max {max(values):.3f} s')
    for robot in ROBOTS:
        c = counters[robot]
        print(f'{robot}: ' + '; '.join(f'{t} published {published[robot].get(t, "-")} received {v["received"]} '
                                       f'forwarded {v["forwarded"]} downsampled {v["downsampled"]} '
                                       f'dropped {v["dropped"]}' for t, v in sorted(c.items())))
    worst_in_view = {robot: view[robot][-1]['diagnostics_latency_max_s'] for robot in ROBOTS}
    print(f'fleet view: worst /diagnostics latency per robot {worst_in_view} s; states seen '
          f'{ {robot: sorted({r["state"] for r in rows}) for robot, rows in view.items()} }')
    assert max(via_stamp) < ALARM_BOUND_S and max(via_header) < ALARM_BOUND_S
    assert all(latency is not None and latency < ALARM_BOUND_S for latency in worst_in_view.values())
    assert all(any(r['state'] == 'running' for r in rows) for rows in view.values())
    assert {r['key'].split('/')[0] for r in alarms if STATUS in r['statuses']} == set(ROBOTS)
    for robot, samples in truth.items():
        c = counters[robot]['/plant/truth']
        span = samples[-1]['pub'] - samples[0]['pub']
        assert c['downsampled'] > 0 and len(samples) == c['forwarded']
        # the limiter's guarantee, whatever the load: at most 10 Hz on average (admission slots 0.1 s apart)
        assert (len(samples) - 1) / span <= 10.0 * 1.01, f'{robot}: /plant/truth at {(len(samples) - 1) / span:.2f} Hz'
