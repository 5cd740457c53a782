"""Synthetic ROS publishers of the interface-contract topics (docs/INTERFACES.md), for bridge tests and
benchmarks while the plant is not running.

Every message is a pure function of its sequence number ``seq`` (:func:`fields`), so a remote client can
check that what it decoded is *identical* to what was published: the first number of each message is
``seq`` itself (JointState ``position[0]``, Odometry ``pose.pose.position.x``, WrenchStamped
``wrench.force.x``), the others are sines of it; ``header.stamp`` is ``seq / rate`` [s] (sim-time-like),
or the wall clock at publication with ``--wall-stamp`` (latency measurement).

Run: ``python -m piperack.bridge.synthetic --rate /joint_states=100 --duration 5 --ros-args ...``; it
waits (bounded) for a subscriber on every topic, publishes, then prints one JSON line of counts.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

ARM_JOINTS = tuple(f'arm_joint_{i}' for i in range(1, 22))
WHEEL_JOINTS = ('wheel_1_front', 'wheel_1_rear', 'wheel_2_front', 'wheel_2_rear')
JOINT_NAMES = ARM_JOINTS + WHEEL_JOINTS

TOPIC_TYPES = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/rover/odom': 'nav_msgs/msg/Odometry',
    '/probe/wrench': 'geometry_msgs/msg/WrenchStamped',
    '/planner/path': 'nav_msgs/msg/Path',
}
LATCHED = frozenset({'/planner/path'})  # RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1 (docs/INTERFACES.md)


def _wave(seq: int, k: int) -> float:
    return math.sin(0.01 * seq + 0.37 * k)


def fields(topic: str, seq: int) -> dict[str, Any]:
    """The content of message ``seq`` of ``topic`` (without the header stamp), as nested plain values."""
    if topic == '/joint_states':
        n = len(JOINT_NAMES)
        return {'header': {'frame_id': ''}, 'name': list(JOINT_NAMES),
                'position': [float(seq)] + [_wave(seq, k) for k in range(1, n)],
                'velocity': [_wave(seq, k + n) for k in range(n)],
                'effort': [_wave(seq, k + 2 * n) for k in range(n)]}
    if topic == '/rover/odom':
        roll = 0.1 * _wave(seq, 1)
        return {'header': {'frame_id': 'world'}, 'child_frame_id': 'rover_body',
                'pose': {'pose': {'position': {'x': float(seq), 'y': _wave(seq, 2), 'z': _wave(seq, 3)},
                                  'orientation': {'x': math.sin(roll / 2), 'y': 0.0, 'z': 0.0,
                                                  'w': math.cos(roll / 2)}},
                         'covariance': [0.0] * 36},
                'twist': {'twist': {'linear': {'x': _wave(seq, 4), 'y': 0.0, 'z': 0.0},
                                    'angular': {'x': _wave(seq, 5), 'y': 0.0, 'z': 0.0}},
                          'covariance': [0.0] * 36}}
    if topic == '/probe/wrench':
        return {'header': {'frame_id': 'probe_tip'},
                'wrench': {'force': {'x': float(seq), 'y': _wave(seq, 6), 'z': -5.0 + _wave(seq, 7)},
                           'torque': {'x': _wave(seq, 8), 'y': _wave(seq, 9), 'z': 0.0}}}
    if topic == '/planner/path':
        return {'header': {'frame_id': 'world'},
                'poses': [{'header': {'frame_id': 'world'},
                           'pose': {'position': {'x': float(seq) if k == 0 else _wave(seq, k), 'y': 0.1 * k,
                                                 'z': 1.0},
                                    'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}}
                          for k in range(3)]}
    raise KeyError(f'no synthetic content for {topic}')


def seq_of(topic: str, plain: dict[str, Any]) -> int:
    """Recover ``seq`` from a decoded message given as plain nested values (telemetry's ``to_plain``)."""
    if topic == '/joint_states':
        return int(plain['position'][0])
    if topic == '/rover/odom':
        return int(plain['pose']['pose']['position']['x'])
    if topic == '/planner/path':
        return int(plain['poses'][0]['pose']['position']['x'])
    return int(plain['wrench']['force']['x'])


def _fill(msg: Any, values: dict[str, Any]) -> None:
    for name, value in values.items():
        if isinstance(value, dict):
            _fill(getattr(msg, name), value)
        elif name == 'poses':
            from geometry_msgs.msg import PoseStamped
            poses = []
            for item in value:
                pose = PoseStamped()
                _fill(pose, item)
                poses.append(pose)
            setattr(msg, name, poses)
        else:
            setattr(msg, name, value)


def parse_rates(entries: list[str]) -> dict[str, float]:
    rates = {}
    for entry in entries:
        topic, _, hz = entry.partition('=')
        if topic not in TOPIC_TYPES:
            raise SystemExit(f'unknown synthetic topic {topic!r} (known: {", ".join(TOPIC_TYPES)})')
        rates[topic] = float(hz)
    return rates


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.utilities import remove_ros_args

    from piperack.runtime.dds import use_discovery_profile

    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(prog='piperack.bridge.synthetic')
    parser.add_argument('--rate', action='append', required=True, metavar='TOPIC=HZ')
    parser.add_argument('--duration', type=float, required=True, help='publishing time [s]')
    parser.add_argument('--wait-subscribers', type=float, default=10.0, help='max wait [s]')
    parser.add_argument('--wall-stamp', action='store_true', help='stamp with the wall clock')
    parser.add_argument('--depth', type=int, default=10, help='KEEP_LAST depth of the reliable writers')
    parser.add_argument('--linger', type=float, default=0.5,
                        help='time the writers stay alive after the last sample [s]')
    args = parser.parse_args(remove_ros_args(argv)[1:])
    rates = parse_rates(args.rate)

    use_discovery_profile()
    rclpy.init(args=argv)
    node = rclpy.create_node('synthetic_publisher')
    import geometry_msgs.msg
    import nav_msgs.msg
    import sensor_msgs.msg
    classes = {'/joint_states': sensor_msgs.msg.JointState, '/rover/odom': nav_msgs.msg.Odometry,
               '/probe/wrench': geometry_msgs.msg.WrenchStamped, '/planner/path': nav_msgs.msg.Path}
    reliable = QoSProfile(depth=args.depth, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publishers = {t: node.create_publisher(classes[t], t, latched if t in LATCHED else reliable) for t in rates}
    deadline = time.monotonic() + args.wait_subscribers
    while (time.monotonic() < deadline and rclpy.ok()
           and not all(p.get_subscription_count() for p in publishers.values())):
        time.sleep(0.02)
    matched = all(p.get_subscription_count() for p in publishers.values())
    time.sleep(0.2)  # let the matched readers finish their reliable handshake before the first sample

    counts = {t: 0 for t in rates}
    start = time.monotonic()
    due = {t: start for t in rates}
    late_max = 0.0
    while rclpy.ok():
        topic = min(due, key=due.__getitem__)
        now = time.monotonic()
        if due[topic] - start >= args.duration:
            break
        if due[topic] > now:
            time.sleep(due[topic] - now)
        else:
            late_max = max(late_max, now - due[topic])
        seq = counts[topic]
        msg = classes[topic]()
        _fill(msg, fields(topic, seq))
        stamp_ns = time.time_ns() if args.wall_stamp else round(seq * 1e9 / rates[topic])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        publishers[topic].publish(msg)
        counts[topic] += 1
        due[topic] = start + counts[topic] / rates[topic]
    elapsed = time.monotonic() - start
    print(json.dumps({'published': counts, 'elapsed_s': elapsed, 'matched': matched,
                      'max_lateness_s': late_max}), flush=True)
    linger_end = time.monotonic() + args.linger  # writers stay alive: retransmissions, latched late joiners
    while time.monotonic() < linger_end and rclpy.ok():  # SIGTERM/SIGINT shut the context down
        time.sleep(0.02)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
