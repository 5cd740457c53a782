"""Router killed and restarted: telemetry resumes by itself and the ROS side never stalls.

Processes: `piperack zenoh-router`, zenoh_bridge_node (client of the router), a synthetic 100 Hz
/joint_states publisher, and a Zenoh client here (also a client of the router).
"""
from __future__ import annotations

import json
import threading
import time

import pytest
from rosbags.typesys import Stores, get_typestore

from bridge_helpers import (
    PYTHON,
    bridge_args,
    client_session,
    free_port,
    ros_env,
    start_router,
    wait_for,
    write_bridge_params,
)

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(90)]

RATE_HZ = 100.0
DURATION_S = 7.0
RESUME_DEADLINE_S = 2.0  # the requirement: telemetry flows again within 2 s of the router's return


def router_ready(processes, endpoint, env, name):
    """The router and the wall time it was ready at."""
    return start_router(processes, endpoint, name, env=env), time.time()


def test_router_restart(processes, tmp_path):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    env = ros_env()
    endpoint = f'tcp/127.0.0.1:{free_port()}'
    router, _ = router_ready(processes, endpoint, env, 'router1')
    params = write_bridge_params(tmp_path / 'bridge.yaml', mode='client', connect=[endpoint], listen=[],
                                 allow=['/joint_states', '/diagnostics'])
    bridge = processes.start('bridge', bridge_args(params), env)
    session = client_session(endpoint)
    lock = threading.Lock()
    received: list[tuple[int, float]] = []  # (seq, receive time)
    diagnostics: list[bytes] = []

    def on_joint_states(sample):
        msg = typestore.deserialize_cdr(sample.payload.to_bytes(), 'sensor_msgs/msg/JointState')
        with lock:
            received.append((int(msg.position[0]), time.time()))

    def on_diagnostics(sample):
        with lock:
            diagnostics.append(sample.payload.to_bytes())

    subscribers = [session.declare_subscriber('joint_states', on_joint_states),
                   session.declare_subscriber('diagnostics', on_diagnostics)]
    publisher = processes.start('publisher', [
        PYTHON, '-m', 'piperack.bridge.synthetic', '--rate', f'/joint_states={RATE_HZ:g}',
        '--duration', str(DURATION_S), '--wall-stamp'], env)
    wait_for(lambda: len(received) >= 100, 30, '100 samples through the router')

    processes.stop(router, kill=True)
    with lock:
        last_before = received[-1][0]
    time.sleep(0.5)
    router2, ready = router_ready(processes, endpoint, env, 'router2')
    wait_for(lambda: received[-1][1] > ready, 10, 'telemetry after the router restart')
    with lock:
        first_after = next((seq, t) for seq, t in received if t > ready)
    resume_s = first_after[1] - ready
    print(f'router down ~0.5 s; telemetry resumed {resume_s:.3f} s after the new router was ready '
          f'(last seq before {last_before}, first after {first_after[0]})')

    publisher.wait(timeout=30)
    report = json.loads(processes.output(publisher)[0].strip().splitlines()[-1])
    total = report['published']['/joint_states']
    assert total == int(RATE_HZ * DURATION_S)
    print(f'publisher: {total} samples in {report["elapsed_s"]:.3f} s, '
          f'worst lateness {1e3 * report["max_lateness_s"]:.2f} ms')

    def final_stats():
        with lock:
            raw = diagnostics[-1] if diagnostics else None
        if raw is None:
            return None
        msg = typestore.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray')
        for status in msg.status:
            if status.name.endswith(': /joint_states'):
                values = {kv.key: int(kv.value) for kv in status.values if kv.value.isdigit()}
                accounted = values['forwarded'] + values['dropped'] == values['received']
                return values if values['received'] == total and accounted else None
        return None

    wait_for(lambda: final_stats() is not None, 15, 'final bridge counters on /diagnostics')
    stats = final_stats()
    for subscriber in subscribers:
        subscriber.undeclare()
    session.close()
    assert bridge.poll() is None and router2.poll() is None

    assert resume_s < RESUME_DEADLINE_S
    # the ROS side never stalled: the bridge took every published sample, outage or not
    assert stats['received'] == total
    assert stats['forwarded'] + stats['dropped'] == total
    # after resuming, nothing is lost up to the end of the run
    with lock:
        after = [seq for seq, t in received if t > ready]
    assert after == list(range(first_after[0], total))
