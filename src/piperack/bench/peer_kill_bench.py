"""Peer-kill benchmark: does a subscriber killed with SIGKILL stall its publisher, per DDS transport?

A publisher sends sensor_msgs/JointState of 26 joints (the plant's /joint_states) as fast as a 1 ms
sleep lets it, reliable, depth 10 (the subscribers: reliable, depth 2, as the controllers' state), and
writes a heartbeat file (messages published, its CPU time) every 50 publications.  Subscribers are
started one after another in its ROS domain; each is killed with SIGKILL at a random time (seeded,
0.05-1 s after its first message), and the publisher must publish on within ``STALL_S`` after the
kill.  A publisher that does not is counted as stalled, killed, and replaced by a fresh one; so is one
that a fresh subscriber does not match within ``FIRST_MESSAGE_S`` (counted as unmatched).

Transports, both on this host only:

- ``udp``: what a run uses (piperack.runtime.dds.local_dds_environment): ``SUBNET`` discovery with
  127.0.0.1 as the static peer and a profile whose only transport is UDPv4 bound to 127.0.0.1; no
  shared-memory segment is mapped.
- ``shm``: what a run used before, and what rmw's ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` gives:
  Fast DDS's shared-memory transport beside UDP on loopback.  Under LOCALHOST the participant maps Fast
  DDS's shared-memory segments (/proc/<pid>/maps: ``/dev/shm/fastrtps_*``) even with a profile whose
  only transport is UDP, so this wheel's rmw_fastrtps adds the transport itself.

Reported per transport: kills, the kill numbers that stalled and that found no match, and the
publisher's CPU per publication [ms] (its heartbeat's CPU over its count).
"""
from __future__ import annotations

import json
import os
import random
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from piperack.bench.timing import bench_main, machine
from piperack.bench.transport_bench import joint_state_sample
from piperack.interface import STATE
from piperack.runtime.dds import local_dds_environment, shared_memory_environment, without_dds_settings

MODULE = 'piperack.bench.peer_kill_bench'
DOMAIN = 94
STALL_S = 1.5          # the publisher must have published again this long after a kill
FIRST_MESSAGE_S = 30.0  # a subscriber's start-up and discovery, on a loaded machine
TRANSPORTS = ('shm', 'udp')


def transport_env(transport: str, workdir: Path, domain: int) -> dict[str, str]:
    """The environment of the benchmark's processes for ``transport``."""
    env = without_dds_settings(os.environ)
    if transport == 'udp':
        env.update(local_dds_environment(workdir / transport))
    elif transport == 'shm':
        env.update(shared_memory_environment(workdir / transport))
    else:
        raise ValueError(f'transport {transport!r}: expected one of {TRANSPORTS}')
    env.update(ROS_DOMAIN_ID=str(domain), OPENBLAS_NUM_THREADS='1', PYTHONUNBUFFERED='1')
    return env


def publisher(heartbeat: str) -> None:
    import rclpy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('peer_kill_pub')
    pub = node.create_publisher(JointState, 'joint_states', 10)
    msg = joint_state_sample()
    path, tmp = Path(heartbeat), Path(heartbeat + '.tmp')
    n = 0
    while True:   # until the benchmark kills it
        pub.publish(msg)
        n += 1
        if n % 50 == 0:
            tmp.write_text(json.dumps({'published': n, 'cpu_s': time.process_time()}))
            tmp.replace(path)
        time.sleep(0.001)


def subscriber() -> None:
    import rclpy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('peer_kill_sub')
    seen = {'first': False}

    def on_msg(_: JointState) -> None:
        if not seen['first']:
            seen['first'] = True
            print('first', flush=True)

    node.create_subscription(JointState, 'joint_states', on_msg, STATE.depth)   # the controllers' state QoS
    while True:   # until the benchmark kills it
        rclpy.spin_once(node, timeout_sec=0.1)


def _read(heartbeat: Path) -> dict:
    try:
        return json.loads(heartbeat.read_text())
    except (OSError, ValueError):
        return {'published': 0, 'cpu_s': 0.0}


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
    proc.wait()


def _wait_line(proc: subprocess.Popen, timeout_s: float) -> bool:
    """Whether ``proc`` printed its 'first' line within ``timeout_s``."""
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    return bool(ready) and proc.stdout.readline().strip() == 'first'


def measure(transport: str, kills: int, domain: int, seed: int = 1) -> dict:
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix='peer_kill_') as tmp:
        work = Path(tmp)
        env = transport_env(transport, work, domain)
        cmd = [sys.executable, '-m', MODULE]
        stalls: list[int] = []
        unmatched: list[int] = []
        cpu_per_pub: list[float] = []
        n_pub = 0

        def start_publisher() -> tuple[subprocess.Popen, Path]:
            nonlocal n_pub
            n_pub += 1
            beat = work / f'heartbeat-{n_pub}.json'
            return subprocess.Popen([*cmd, 'pub', str(beat)], env=env, stdout=subprocess.DEVNULL), beat

        pub, beat = start_publisher()
        try:
            for k in range(kills):
                sub = subprocess.Popen([*cmd, 'sub'], env=env, stdout=subprocess.PIPE, text=True)
                matched = _wait_line(sub, FIRST_MESSAGE_S)
                time.sleep(rng.uniform(0.05, 1.0))
                before = _read(beat)['published']
                _kill(sub)
                if not matched:   # a publisher no fresh subscriber matches within FIRST_MESSAGE_S is wedged
                    unmatched.append(k)
                    _kill(pub)
                    pub, beat = start_publisher()
                    continue
                deadline = time.monotonic() + STALL_S
                while _read(beat)['published'] == before and time.monotonic() < deadline:
                    time.sleep(0.05)
                if _read(beat)['published'] == before:
                    stalls.append(k)
                    last = _read(beat)
                    cpu_per_pub.append(1e3 * last['cpu_s'] / max(1, last['published']))
                    _kill(pub)
                    pub, beat = start_publisher()
            last = _read(beat)
            cpu_per_pub.append(1e3 * last['cpu_s'] / max(1, last['published']))
        finally:
            _kill(pub)
    return {'transport': transport, 'kills': kills, 'stalls': len(stalls), 'stalled_at_kill': stalls,
            'unmatched_at_kill': unmatched,
            'publisher_cpu_ms_per_publication': sorted(round(c, 4) for c in cpu_per_pub)}


def run(quick: bool = False) -> dict:
    kills = 20 if quick else 60
    out: dict = {'machine': machine(), 'kills_per_transport': kills, 'stall_s': STALL_S}
    for i, transport in enumerate(TRANSPORTS):
        out[transport] = measure(transport, kills, DOMAIN + i)
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ['pub']:
        publisher(args[1])
        return 0
    if args[:1] == ['sub']:
        subscriber()
        return 0
    return bench_main(run, 'peer_kill_bench', __doc__, args)


if __name__ == '__main__':
    sys.exit(main())
