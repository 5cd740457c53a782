"""Discovery benchmark: how long a participant that joins late takes to be seen, per Fast DDS profile.

A watcher process joins an isolated ROS domain first; one second later a late joiner creates a node
with one publisher; the watcher reports the time from the joiner's "created" line to the moment its
graph shows the joiner's node and publisher (rclpy's graph queries, which the launcher's
``wait_connected`` uses).  Profiles: Fast DDS's defaults (a participant announces itself every 3 s after
five initial announcements) and piperack's (piperack.runtime.dds.fastdds_profile: every
LEASE_ANNOUNCEMENT_S), set for both processes, in rounds that alternate the two.  The price of the
shorter period: the CPU that IDLE_PARTICIPANTS participants (a run's graph: its nodes and the
launcher), each with one node and nothing else, use while they only announce themselves, per profile.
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
from piperack.runtime.dds import LEASE_ANNOUNCEMENT_S, local_dds_environment
from piperack.runtime.procfs import process_cpu_s

DOMAIN = 97
IDLE_PARTICIPANTS = 6
IDLE = '''
import os
import time
import rclpy
rclpy.init()
node = rclpy.create_node(f'idle_{os.getpid()}')
print('up', flush=True)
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
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_LOCALHOST_ONLY', 'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')}
    return {**env, 'ROS_DOMAIN_ID': str(DOMAIN), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', **profile}


def seen_after_s(profile: dict[str, str]) -> float:
    """One round: seconds from the late joiner's creation to the watcher seeing its node and publisher."""
    out = subprocess.run([sys.executable, '-c', WATCHER, JOINER], env=_env(profile), capture_output=True,
                         text=True, timeout=60, check=True)
    return float(out.stdout.split()[-1])


def idle_cpu_ms_per_s(profile: dict[str, str], seconds: float) -> float:
    """CPU [ms per s of wall time] of IDLE_PARTICIPANTS idle participants, all threads, after discovery."""
    procs = [subprocess.Popen([sys.executable, '-c', IDLE], env=_env(profile), stdout=subprocess.PIPE, text=True)
             for _ in range(IDLE_PARTICIPANTS)]
    try:
        for p in procs:
            p.stdout.readline()
        time.sleep(3.0)   # past the initial announcements and the discovery among them
        before, t0 = sum(process_cpu_s(p.pid) for p in procs), time.monotonic()
        time.sleep(seconds)
        return (sum(process_cpu_s(p.pid) for p in procs) - before) / (time.monotonic() - t0) * 1e3
    finally:
        for p in procs:
            p.kill()
            p.wait()


def run(quick: bool = False) -> dict:
    rounds = 4 if quick else 12
    with tempfile.TemporaryDirectory() as tmp:
        profiles = {'fastdds_default': {}, 'piperack': local_dds_environment(Path(tmp))}
        seen: dict[str, list[float]] = {name: [] for name in profiles}
        idle: dict[str, list[float]] = {name: [] for name in profiles}
        for _ in range(rounds):
            for name, profile in profiles.items():
                seen[name].append(seen_after_s(profile))
        for _ in range(2):
            for name, profile in profiles.items():
                idle[name].append(idle_cpu_ms_per_s(profile, 5.0 if quick else 15.0))
    result = {'machine': machine(), 'rounds': rounds, 'lease_announcement_s': LEASE_ANNOUNCEMENT_S}
    for name, times in seen.items():
        t = np.asarray(times)
        result[name] = {'median_s': float(np.median(t)), 'p90_s': float(np.percentile(t, 90)),
                        'max_s': float(t.max()), 'over_1s': int((t > 1.0).sum()),
                        f'idle_cpu_ms_per_s_of_{IDLE_PARTICIPANTS}_participants': float(np.mean(idle[name]))}
    return result


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'discovery_bench', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
