"""Discovery benchmark: how long a participant that joins late takes to be seen, per DDS environment.

A watcher process joins an isolated ROS domain first; one second later a late joiner creates a node
with one publisher; the watcher reports the time from the joiner's "created" line to the moment its
graph shows the joiner's node and publisher (rclpy's graph queries, which the launcher's
``wait_connected`` uses).  Environments, set for every process, in rounds that alternate them:
Fast DDS's defaults (a participant announces itself every 3 s after five initial announcements, rmw's
LOCALHOST range); the same range with piperack's announcement period (piperack.runtime.dds: every
LEASE_ANNOUNCEMENT_S) and the built-in transports, shared memory among them (``piperack_shm``: what a
run used before); and a run's environment (``piperack``: piperack.runtime.dds.local_dds_environment,
UDP on loopback only, unicast discovery to 127.0.0.1).  Then MESH_PARTICIPANTS participants (a run's
graph: its nodes, the recorder, the bridge and the launcher), each with one node and nothing else,
started together: the time until each one's graph lists every node, whether every one does (Fast DDS
sends its first unicast announcements to only 4 participant ports of a static peer), and the CPU they
use while they only announce themselves.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from piperack.bench.timing import bench_main, machine
from piperack.runtime.dds import (
    LEASE_ANNOUNCEMENT_S,
    local_dds_environment,
    shared_memory_environment,
    without_dds_settings,
)
from piperack.runtime.procfs import process_cpu_s

DOMAIN = 97
MESH_PARTICIPANTS = 8
MESH_TIMEOUT_S = 30.0
IDLE = f'''
import os
import time
import rclpy
rclpy.init()
node = rclpy.create_node(f'idle_{{os.getpid()}}')
t0 = time.monotonic()
while len([n for n in node.get_node_names() if n.startswith('idle_')]) < {MESH_PARTICIPANTS}:
    if time.monotonic() - t0 > {MESH_TIMEOUT_S}:
        break
    time.sleep(0.01)
print(time.monotonic() - t0, len([n for n in node.get_node_names() if n.startswith('idle_')]), flush=True)
time.sleep(120)
'''
JOINER = '''
import time
import rclpy
from std_msgs.msg import Empty
rclpy.init()
node = rclpy.create_node('late_joiner')
node.create_publisher(Empty, '/late', 1)
print(time.time(), flush=True)
time.sleep(30)
'''
WATCHER = '''
import subprocess, sys, time
import rclpy
rclpy.init()
node = rclpy.create_node('watcher')
time.sleep(1.0)
joiner = subprocess.Popen([sys.executable, '-c', sys.argv[1]], stdout=subprocess.PIPE, text=True)
created = float(joiner.stdout.readline())
while not ('late_joiner' in node.get_node_names() and node.get_publishers_info_by_topic('/late')):
    time.sleep(0.005)
print(max(0.0, time.time() - created), flush=True)
joiner.kill()
joiner.wait()
'''


def _env(profile: dict[str, str]) -> dict[str, str]:
    return {**without_dds_settings(os.environ), 'ROS_DOMAIN_ID': str(DOMAIN),
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', **profile}


def seen_after_s(profile: dict[str, str]) -> float:
    """One round: seconds from the late joiner's creation to the watcher seeing its node and publisher."""
    out = subprocess.run([sys.executable, '-c', WATCHER, JOINER], env=_env(profile), capture_output=True,
                         text=True, timeout=60, check=True)
    return float(out.stdout.split()[-1])


def mesh(profile: dict[str, str], seconds: float) -> tuple[list[float], int, float]:
    """MESH_PARTICIPANTS participants started together: the seconds until each one's graph listed all of
    them, how many never did within MESH_TIMEOUT_S, and their CPU afterwards [ms per s of wall time,
    all threads, all of them]."""
    procs = [subprocess.Popen([sys.executable, '-c', IDLE], env=_env(profile), stdout=subprocess.PIPE, text=True)
             for _ in range(MESH_PARTICIPANTS)]
    try:
        seen = [p.stdout.readline().split() for p in procs]
        complete = [float(t) for t, n in seen if int(n) == MESH_PARTICIPANTS]
        time.sleep(1.0)
        before, t0 = sum(process_cpu_s(p.pid) for p in procs), time.monotonic()
        time.sleep(seconds)
        cpu = (sum(process_cpu_s(p.pid) for p in procs) - before) / (time.monotonic() - t0) * 1e3
        return complete, MESH_PARTICIPANTS - len(complete), cpu
    finally:
        for p in procs:
            p.kill()
            p.wait()


def run(quick: bool = False) -> dict:
    rounds = 4 if quick else 12
    with tempfile.TemporaryDirectory() as tmp:
        profiles = {'fastdds_default': {}, 'piperack_shm': shared_memory_environment(Path(tmp) / 'shm'),
                    'piperack': local_dds_environment(Path(tmp) / 'run')}
        seen: dict[str, list[float]] = {name: [] for name in profiles}
        meshes: dict[str, list[tuple[list[float], int, float]]] = {name: [] for name in profiles}
        for _ in range(rounds):
            for name, profile in profiles.items():
                seen[name].append(seen_after_s(profile))
        for _ in range(2):
            for name, profile in profiles.items():
                meshes[name].append(mesh(profile, 5.0 if quick else 15.0))
    result = {'machine': machine(), 'rounds': rounds, 'lease_announcement_s': LEASE_ANNOUNCEMENT_S}
    for name, times in seen.items():
        t = np.asarray(times)
        complete = np.asarray([s for m in meshes[name] for s in m[0]])
        mesh_of = f'mesh_of_{MESH_PARTICIPANTS}'
        result[name] = {'median_s': float(np.median(t)), 'p90_s': float(np.percentile(t, 90)),
                        'max_s': float(t.max()), 'over_1s': int((t > 1.0).sum()),
                        f'{mesh_of}_all_seen_max_s': float(complete.max()) if complete.size else None,
                        f'{mesh_of}_incomplete': sum(m[1] for m in meshes[name]),
                        f'{mesh_of}_idle_cpu_ms_per_s': float(np.mean([m[2] for m in meshes[name]]))}
    return result


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'discovery_bench', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
