"""Alarms never wait behind data: with the data lane blocked on a throttled link, /diagnostics go through.

Processes: `piperack zenoh-router`, zenoh_bridge_node (client of the router through a 2 Mbit/s relay with
small buffers, tests/system/link_relay.py), a synthetic 1 kHz /joint_states publisher (1108 B CDR:
8.9 Mbit/s, 4.4x what the link carries) and a Zenoh client here, connected to the router directly.  The
data lane's puts block (CongestionControl.BLOCK), its queue drops the oldest samples, and the bridge's
own /diagnostics, on the interactive_high lane, pass the data waiting on the same link: their median
latency while the data lane holds samples is below 0.75 times the /joint_states samples' (both measured
in this one run, so a loaded machine slows both).  The requirement of 1 s is printed, not asserted: a
wall-clock bound fails on a machine busy enough (2.2 s beside three CPU hogs).  At the end every sample
is accounted for: received == forwarded + dropped, and this client got the forwarded.
"""
from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_typestore

from bridge_helpers import PYTHON, bridge_args, client_session, free_port, ros_env, wait_for, write_bridge_params

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'system'))  # the link emulation helper
from link_relay import LinkModel, Relay  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(120)]

RATE_HZ = 1000.0
DURATION_S = 6.0
LINK_BPS = 2e6
PASSING_RATIO = 0.75  # alarms' median latency while the data lane is blocked, at most this times the data's
ALARM_BOUND_S = 1.0  # the requirement: an alarm reaches the monitor within 1 s of its publication (printed)
QUEUE = 200
# Writer and bridge reader keep every sample of the run (KEEP_LAST deep enough): a reliable writer then
# resends what a reader missed, and the reader never overwrites what the bridge has not taken yet, so the
# accounting below holds however late a loaded machine runs either process.
HISTORY = int(RATE_HZ * DURATION_S)
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def statuses(raw: bytes) -> dict[str, dict[str, str]]:
    """The bridge's /diagnostics: status name -> its key/values."""
    msg = TYPESTORE.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray')
    return {s.name: {kv.key: kv.value for kv in s.values} for s in msg.status}


def test_diagnostics_pass_a_blocked_data_lane(processes, tmp_path):
    env = ros_env()
    router_endpoint = f'tcp/127.0.0.1:{free_port()}'
    router = processes.start('router', [PYTHON, '-m', 'piperack.cli.main', 'zenoh-router',
                                        '--listen', router_endpoint], env)
    wait_for(lambda: 'listening' in processes.output(router)[0], 20, 'router ready')
    port = int(router_endpoint.rsplit(':', 1)[1])
    # small kernel buffers on both ends, as a link's queue: what waits is in zenoh's queues, by priority
    relay = Relay(('127.0.0.1', 0), ('127.0.0.1', port),
                  LinkModel(rate_bps=LINK_BPS, backlog_bytes=16384, rcvbuf=16384))
    zenoh_config = tmp_path / 'small_buffers.json5'
    zenoh_config.write_text('{ transport: { link: { tcp: { so_sndbuf: 16384 } } } }')
    params = write_bridge_params(tmp_path / 'bridge.yaml', mode='client', listen=[],
                                 connect=[f'tcp/127.0.0.1:{relay.address[1]}'], zenoh_config=str(zenoh_config),
                                 allow=['/joint_states', '/diagnostics'], queue_size=QUEUE,
                                 drop_policy='oldest', diagnostics_period=0.5, subscription_depth=HISTORY)
    session = client_session(router_endpoint)
    lock = threading.Lock()
    joint_states = [0]
    # (publication [s, header stamp], arrival [s], samples waiting in the data lane, /joint_states counters)
    alarms: list[tuple[float, float, int, dict[str, str]]] = []
    data_latencies: list[float] = []   # arrival - publication of each delivered /joint_states [s]

    def on_joint_states(sample):
        arrival = time.time()
        stamp = TYPESTORE.deserialize_cdr(sample.payload.to_bytes(), 'sensor_msgs/msg/JointState').header.stamp
        with lock:
            joint_states[0] += 1
            data_latencies.append(arrival - (stamp.sec + 1e-9 * stamp.nanosec))

    def on_diagnostics(sample):
        raw = sample.payload.to_bytes()
        msg = TYPESTORE.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray')
        arrival = time.time()
        values = statuses(raw)
        route = values.get('zenoh_bridge_node: /joint_states', {})
        with lock:
            alarms.append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, arrival,
                           int(values['zenoh_bridge_node']['queue data']), route))

    subscribers = [session.declare_subscriber('joint_states', on_joint_states),
                   session.declare_subscriber('diagnostics', on_diagnostics)]
    try:
        bridge = processes.start('bridge', bridge_args(params), env)
        wait_for(lambda: len(alarms) >= 2, 30, 'the bridge\'s /diagnostics through the relay')
        publisher = processes.start('publisher', [
            PYTHON, '-m', 'piperack.bridge.synthetic', '--rate', f'/joint_states={RATE_HZ:g}',
            '--duration', str(DURATION_S), '--wall-stamp', '--depth', str(HISTORY)], env)
        publisher.wait(timeout=60)
        report = json.loads(processes.output(publisher)[0].strip().splitlines()[-1])
        total = report['published']['/joint_states']

        def settled() -> dict[str, str] | None:
            with lock:
                values = alarms[-1][3]
            if not values:
                return None
            counts = {k: int(values[k]) for k in ('received', 'forwarded', 'downsampled', 'dropped')}
            done = counts['received'] == total and counts['forwarded'] + counts['dropped'] == total
            return values if done and joint_states[0] == counts['forwarded'] else None

        try:
            wait_for(lambda: settled() is not None, 40, 'the data lane drained and the final counters')
        except AssertionError as exc:
            with lock:
                last, delivered = alarms[-1][3], joint_states[0]
            raise AssertionError(f'{exc}: {total} published, the last /diagnostics counters {last}, '
                                 f'{delivered} delivered here') from None
        final = settled()
        assert final is not None and bridge.poll() is None
    finally:
        for subscriber in subscribers:
            subscriber.undeclare()
        session.close()
        relay.close()

    with lock:
        latencies = sorted(arr - pub for pub, arr, _, _ in alarms)
        blocked = sorted(arr - pub for pub, arr, waiting, _ in alarms if waiting)
        data = sorted(data_latencies)
        got = joint_states[0]
    print(f'link {LINK_BPS / 1e6:g} Mbit/s, offered {RATE_HZ * 1108 * 8 / 1e6:.1f} Mbit/s: '
          f'/joint_states published {total}, received {final["received"]}, forwarded {final["forwarded"]}, '
          f'dropped {final["dropped"]} (oldest), delivered {got}; relay {relay.counts}')
    print(f'/diagnostics: {len(alarms)} arrived, {len(blocked)} published while the data lane held samples; '
          f'latency median {latencies[len(latencies) // 2]:.3f} s, max {latencies[-1]:.3f} s'
          + (f'; while blocked median {blocked[len(blocked) // 2]:.3f} s, max {blocked[-1]:.3f} s' if blocked else '')
          + f'; /joint_states latency median {data[len(data) // 2]:.3f} s, max {data[-1]:.3f} s; every alarm '
          f'within the {ALARM_BOUND_S:g} s requirement: {latencies[-1] < ALARM_BOUND_S}')
    assert int(final['dropped']) > 0, 'the data lane never dropped: the link was not congested'
    assert len(blocked) >= 3, 'too few /diagnostics published while the data lane was blocked'
    # Routed through the data lane (priorities=['/diagnostics=data']) the alarms' median was 1.02 times the
    # data's; on their own lane 0.44-0.46, quiet or beside three CPU hogs.
    assert blocked[len(blocked) // 2] < PASSING_RATIO * data[len(data) // 2], 'the alarms waited behind the data'
    assert got == int(final['forwarded'])
