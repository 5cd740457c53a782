"""Transport benchmark: CPU of one rclpy subscriber per message received, per executor.

Two processes on loopback in an isolated ROS domain: a publisher sends sensor_msgs/JointState of 26
joints (the plant's /joint_states) at ``RATE_HZ``; the subscriber spins one executor kind for the same
time and reports its process CPU time (user + system, all threads: the DDS threads included) divided
by the messages it received.  Kinds: rclpy's ``SingleThreadedExecutor``, rclpy's experimental
``EventsExecutor`` and piperack's :class:`piperack.nodes.executor.LeanExecutor`.  Each kind runs as
a fresh subscriber against a fresh publisher, in rounds that alternate the kinds (the machine's load
drifts: the ratios to the single-threaded executor are the figures to read).  A subscriber with a
1 Hz steady timer and the default parameter services, as every piperack node has.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

from piperack.bench.timing import bench_main, machine
from piperack.runtime.dds import local_dds_environment
from piperack.runtime.procfs import stat_cpu_s

KINDS = ('single_threaded', 'events', 'lean')
RATE_HZ = 500.0
N_JOINTS = 26
DOMAIN = 93
MODULE = 'piperack.bench.transport_bench'


def _env(domain: int) -> dict[str, str]:
    env = dict(os.environ, **local_dds_environment(), ROS_DOMAIN_ID=str(domain), OPENBLAS_NUM_THREADS='1')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def thread_cpu() -> dict[str, float]:
    """CPU seconds of this process' threads by thread name (Linux /proc), summed over equal names."""
    out: dict[str, float] = {}
    for tid in os.listdir('/proc/self/task'):
        try:
            with open(f'/proc/self/task/{tid}/comm') as f:
                name = f.read().strip()
            cpu = stat_cpu_s(f'/proc/self/task/{tid}/stat')
        except OSError:
            continue
        out[name] = out.get(name, 0.0) + cpu
    return out


def joint_state_sample():
    """The benchmarks' sample: a sensor_msgs/JointState of N_JOINTS joints, as the plant's /joint_states."""
    from sensor_msgs.msg import JointState
    return JointState(name=[f'j{i}' for i in range(N_JOINTS)], position=[0.1] * N_JOINTS,
                      velocity=[0.2] * N_JOINTS, effort=[0.3] * N_JOINTS)


def publisher(duration: float) -> None:
    import rclpy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('transport_bench_pub')
    pub = node.create_publisher(JointState, 'joint_states', 10)
    msg = joint_state_sample()
    t0 = time.monotonic()
    while pub.get_subscription_count() == 0 and time.monotonic() - t0 < 20.0:
        time.sleep(0.01)
    time.sleep(0.5)
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < duration:
        k += 1
        pub.publish(msg)
        time.sleep(max(0.0, t0 + k / RATE_HZ - time.monotonic()))
    print(json.dumps({'published': k}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def subscriber(kind: str, duration: float) -> None:
    import rclpy
    from rclpy.clock import Clock, ClockType
    from sensor_msgs.msg import JointState
    rclpy.init()
    if kind == 'single_threaded':
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor()
    elif kind == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    else:
        from piperack.nodes.executor import LeanExecutor
        executor = LeanExecutor()
    node = rclpy.create_node('transport_bench_sub')
    count = {'n': 0, 'first': None}

    def on_msg(msg: JointState) -> None:
        if count['first'] is None:
            count['first'] = (time.process_time(), time.monotonic())
        count['n'] += 1

    node.create_subscription(JointState, 'joint_states', on_msg, 10)
    node.create_timer(1.0, lambda: None, clock=Clock(clock_type=ClockType.STEADY_TIME))
    executor.add_node(node)
    t_end = time.monotonic() + duration + 25.0
    while time.monotonic() < t_end:
        executor.spin_once(timeout_sec=0.05)
        if count['first'] is not None and time.monotonic() - count['first'][1] > duration:
            break
    cpu0, wall0 = count['first'] or (time.process_time(), time.monotonic())
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    print(json.dumps({'kind': kind, 'received': count['n'], 'cpu_s': cpu, 'wall_s': wall,
                      'threads': thread_cpu()}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def measure(kind: str, duration: float, domain: int) -> dict:
    env = _env(domain)
    sub = subprocess.Popen([sys.executable, '-m', MODULE, 'sub', kind, str(duration)], env=env,
                           stdout=subprocess.PIPE, text=True)
    pub = subprocess.Popen([sys.executable, '-m', MODULE, 'pub', str(duration + 2.0)], env=env,
                           stdout=subprocess.PIPE, text=True)
    out_sub, _ = sub.communicate(timeout=duration + 60)
    pub.communicate(timeout=duration + 60)
    result = json.loads(out_sub.strip().splitlines()[-1])
    result['cpu_ms_per_msg'] = 1e3 * result['cpu_s'] / max(1, result['received'])
    return result


def run(quick: bool = False) -> dict:
    duration = 4.0 if quick else 10.0
    rounds = 1 if quick else 3
    samples: dict[str, list[float]] = {k: [] for k in KINDS}
    received: dict[str, list[int]] = {k: [] for k in KINDS}
    for r in range(rounds):
        for i, kind in enumerate(KINDS):
            res = measure(kind, duration, DOMAIN + (r * len(KINDS) + i) % 6)
            samples[kind].append(res['cpu_ms_per_msg'])
            received[kind].append(res['received'])
    base = float(np.median(samples['single_threaded']))
    return {'machine': machine(), 'rate_hz': RATE_HZ, 'duration_s': duration, 'rounds': rounds,
            'kinds': {k: {'cpu_ms_per_msg_median': float(np.median(v)), 'samples': v,
                          'received': received[k], 'ratio_to_single_threaded': float(np.median(v)) / base}
                      for k, v in samples.items()}}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == 'pub':
        publisher(float(argv[1]))
        return 0
    if argv and argv[0] == 'sub':
        subscriber(argv[1], float(argv[2]))
        return 0
    return bench_main(run, 'transport_bench', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
