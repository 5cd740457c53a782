"""A separate rclpy process that injects commands into a running graph (run by test_bad_messages).

    python inject_commands.py KIND[,KIND...] OUT.json DURATION   (KIND: malformed, absurd, foreign;
                                                                 ROS_DOMAIN_ID of the run in the environment)

It waits until the run's readers of every command topic are matched and sim time has started, then
sends each message of the chosen catalogue stamped with the current sim time (the stamp the plant is
waiting for, so a message that got through would be applied).  Paced by sim time (/clock), never by
wall time: one message per fresh clock tick, then GAP_STEPS control periods of sim time for the
rejection of the node that would apply it to appear on /diagnostics; re-sent until it does (at most
MAX_TRIES; a reader that keeps only its newest sample can lose one to the next genuine command).
``foreign`` messages are well-formed, within the limits and current: each is sent SENDS times
whatever the diagnostics say (before and after the genuine command of a step, by chance).  The
injector stops sending at sim time STOP_S before the run's end (``--duration`` of the run, argv[3]),
then watches /joint_states (the plant's applied efforts) until sim time stops advancing.  OUT.json:
per topic [kind, label, expected reason, sends, rejection seen], the sim time when the last was sent and
the largest |applied effort| per joint.
"""
from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from piperack.core import model as rm
from piperack.nodes import common
from piperack.nodes import conversions as cv
from piperack.sim.params import PlantParams

WHEELS, ARM, FORCE = '/rover/wheel_torques', '/arm/joint_torques', '/mpc/stabilizing_force'
READERS = {WHEELS: 2, ARM: 1, FORCE: 1}  # plant + arm controller; plant; arm controller
APPLIED_BY = {WHEELS: 'plant_node', ARM: 'plant_node', FORCE: 'arm_controller_node'}
PERIOD_NS = 10_000_000   # the control period Ts [ns]: the injector's pace
GAP_STEPS = 3            # sim periods to wait for a rejection before re-sending
MAX_TRIES = 20
SENDS = 10               # sends of each foreign message
STOP_S = 0.5             # sim time before the run's end: no send after it
IDLE_S = 2.0             # sim time stopped this long (wall): the run is over


def catalogue(kind: str, arm_names: tuple[str, ...], arm_limit: np.ndarray):
    """(topic, label, message factory of the stamp, the reason a reader must reject it with: a part of
    its diagnostic) of every message of ``kind`` (the reasons are piperack.nodes.conversions.parse_*'s and
    plant_node's)."""
    n, w = len(arm_names), cv.EQUIVALENT_WHEELS

    def joints(names, effort):
        return lambda ns: cv.joint_state_msg(ns, names, effort=effort)

    def wrench(frame, values):
        return lambda ns: cv.wrench_msg(ns, frame, values)
    if kind == 'foreign':  # plant_node._origin: another writer's publication sequence
        return [(WHEELS, '0.8 N m on both wheels', joints(w, (0.8, -0.8)),
                 'does not continue the stream of mpc_node'),
                (ARM, '0.5 N m on every arm joint', joints(arm_names, (0.5,) * n),
                 'does not continue the stream of arm_controller_node')]
    if kind == 'absurd':  # the plant rejects torques beyond its limits (plant_node._accept)
        return [(WHEELS, '1e9 N m on both wheels', joints(w, (1e9, -1e9)),
                 f'effort of {w[0]} = 1e+09 N m exceeds the limit {PlantParams().wheel_torque_limit:.4g} N m'),
                (ARM, '1e9 N m on every arm joint', joints(arm_names, (1e9,) * n),
                 f'effort of {arm_names[0]} = 1e+09 N m exceeds the limit {arm_limit[0]:.4g} N m')]
    return [
        (WHEELS, 'NaN', joints(w, (math.nan, 0.0)), 'effort: non-finite value at index 0'),
        (WHEELS, '+Inf', joints(w, (0.0, math.inf)), 'effort: non-finite value at index 1'),
        (WHEELS, '1 value for 2 joints', lambda ns: _raw(ns, list(w), [0.1]), 'effort: 1 values for 2 joints'),
        (WHEELS, '3 values for 2 joints', lambda ns: _raw(ns, list(w), [0.1] * 3), 'effort: 3 values for 2 joints'),
        (WHEELS, 'unknown joint name', joints(('wheel_1', 'wheel_3'), (0.1, 0.1)),
         "joint names do not match: missing ['wheel_2'], unknown ['wheel_3']"),
        (WHEELS, 'duplicate joint name', joints(('wheel_1', 'wheel_1'), (0.1, 0.1)),
         "duplicate joint names in ['wheel_1', 'wheel_1']"),
        (ARM, 'NaN', joints(arm_names, (math.nan,) + (0.0,) * (n - 1)), 'effort: non-finite value at index 0'),
        (ARM, '-Inf', joints(arm_names, (0.0,) * (n - 1) + (-math.inf,)),
         f'effort: non-finite value at index {n - 1}'),
        (ARM, f'{n - 1} values for {n} joints', lambda ns: _raw(ns, list(arm_names), [0.0] * (n - 1)),
         f'effort: {n - 1} values for {n} joints'),
        (ARM, 'unknown joint name', joints(arm_names[:-1] + ('elbow_x',), (0.0,) * n),
         f"joint names do not match: missing ['{arm_names[-1]}'], unknown ['elbow_x']"),
        (FORCE, 'NaN force', wrench(cv.WORLD_FRAME, (math.nan,) + (0.0,) * 5), 'wrench: non-finite value at index 0'),
        (FORCE, 'Inf moment', wrench(cv.WORLD_FRAME, (0.0,) * 3 + (math.inf, 0.0, 0.0)),
         'wrench: non-finite value at index 3'),
        (FORCE, 'wrong frame', wrench('base_link', (0.0,) * 6), "wrench in frame 'base_link', expected 'world'"),
    ]


def _raw(ns: int, names: list[str], effort: list[float]) -> JointState:
    msg = JointState()
    msg.header.stamp = cv.stamp_msg(ns)
    msg.name, msg.effort = names, effort
    return msg


def main(argv: list[str]) -> int:
    kinds, out, duration = argv[0].split(','), argv[1], float(argv[2])
    stop_ns = int(round(1e9 * (duration - STOP_S)))
    model = rm.load_robot_model()
    rclpy.init(args=[])
    node = rclpy.create_node('fault_injector')
    state = {'ns': None, 'wall': time.monotonic()}
    peak: dict[str, float] = {}

    def on_clock(msg: Clock) -> None:
        state['ns'], state['wall'] = cv.stamp_ns(msg.clock), time.monotonic()

    def on_joints(msg: JointState) -> None:
        for name, e in zip(msg.name, msg.effort):
            peak[name] = max(peak.get(name, 0.0), abs(float(e)))
    said: set[tuple[str, str]] = set()  # (node, message) of every status seen

    def on_diagnostics(msg: DiagnosticArray) -> None:
        said.update((st.name, st.message) for st in msg.status)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, common.SERIES)
    node.create_subscription(Clock, '/clock', on_clock, common.RELIABLE)
    node.create_subscription(JointState, '/joint_states', on_joints, common.RELIABLE)
    # The QoS each topic's contract offers (docs/INTERFACES.md): the arm controller's readers of the MPC's
    # answers request transient local, so only a publisher offering it can reach them.
    pubs = {WHEELS: node.create_publisher(JointState, WHEELS, common.REQUESTS),
            ARM: node.create_publisher(JointState, ARM, common.RELIABLE),
            FORCE: node.create_publisher(WrenchStamped, FORCE, common.REQUESTS)}
    sent: dict[str, list[list]] = {t: [] for t in pubs}

    def spin_until(done) -> bool:
        """Spin until ``done()`` or the run's sim time is over (or the run has stopped): done()."""
        while not done():
            if (state['ns'] or 0) >= stop_ns or time.monotonic() - state['wall'] > IDLE_S:
                return False
            rclpy.spin_once(node, timeout_sec=0.01)
        return True

    def rejected(topic: str, reason: str) -> bool:
        return any(name == APPLIED_BY[topic] and message.startswith(f'rejected {topic}: ') and reason in message
                   for name, message in said)

    deadline = time.monotonic() + 60.0  # discovery: wall time, before the first send
    while time.monotonic() < deadline and not (
            all(pubs[t].get_subscription_count() >= n for t, n in READERS.items()) and (state['ns'] or 0) > 0):
        rclpy.spin_once(node, timeout_sec=0.05)
    state['wall'] = time.monotonic()
    limit = np.minimum(PlantParams().arm_torque_limit, model.effort_limit)
    for kind, (topic, label, make, reason) in [(kind, entry) for kind in kinds
                                               for entry in catalogue(kind, tuple(model.joint_names), limit)]:
        sends, foreign = 0, kind == 'foreign'
        while sends < (SENDS if foreign else MAX_TRIES) and (foreign or not rejected(topic, reason)):
            last = state['ns']
            if not spin_until(lambda: state['ns'] != last):  # a fresh tick: the stamp the plant waits for
                break
            pubs[topic].publish(make(state['ns']))
            sends += 1
            sent_at = state['ns']
            spin_until(lambda: rejected(topic, reason) or state['ns'] >= sent_at + GAP_STEPS * PERIOD_NS)
        sent[topic].append([kind, label, reason, sends, rejected(topic, reason)])
    sent_until_ns = state['ns']
    while time.monotonic() - state['wall'] < IDLE_S:
        rclpy.spin_once(node, timeout_sec=0.05)
    with open(out, 'w') as f:
        json.dump({'sent': sent, 'sent_until_ns': sent_until_ns, 'peak_effort': peak}, f)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
