"""The ROS graph of a piperack run: its nodes and the topic contract (docs/INTERFACES.md).

:data:`TOPICS` is the single source of the interface table: docs/INTERFACES.md and the README carry
:func:`interface_table` verbatim (a test checks it), the launcher checks the running graph against it,
and the plant waits for the subscriptions it lists before its first step.
"""
from __future__ import annotations

from dataclasses import dataclass

PLANT = 'plant_node'
MPC = 'mpc_node'
ARM = 'arm_controller_node'
PLANNER = 'planner_node'
RECORDER = 'recorder_node'
BRIDGE = 'zenoh_bridge_node'
LAUNCHER = 'piperack_launcher'

# Node name -> Python module with main(); started in this order, stopped in reverse.
NODE_MODULES: dict[str, str] = {
    PLANNER: 'piperack.nodes.planner_node',
    MPC: 'piperack.nodes.mpc_node',
    ARM: 'piperack.nodes.arm_controller_node',
    RECORDER: 'piperack.nodes.recorder_node',
    BRIDGE: 'piperack.nodes.zenoh_bridge_node',
    PLANT: 'piperack.nodes.plant_node',
}
REQUIRED_NODES = (PLANT, MPC, ARM)


@dataclass(frozen=True)
class Topic:
    name: str
    type: str
    publisher: str
    subscribers: tuple[str, ...]
    rate: str
    qos: str
    content: str


_SERIES = (LAUNCHER, RECORDER)
TOPICS: tuple[Topic, ...] = (
    Topic('/clock', 'rosgraph_msgs/Clock', PLANT, ('all nodes', LAUNCHER),
          'every control period (100 Hz sim)', 'reliable', 'sim time'),
    Topic('/joint_states', 'sensor_msgs/JointState', PLANT, (MPC, ARM, RECORDER), '100 Hz', 'reliable',
          'names `arm_joint_1..21`, `wheel_1_front`, `wheel_1_rear`, `wheel_2_front`, `wheel_2_rear`; '
          'position [rad], velocity [rad/s], effort = applied torque [N m]'),
    Topic('/rover/odom', 'nav_msgs/Odometry', PLANT, (MPC, ARM, RECORDER), '100 Hz', 'reliable',
          'pose of S in W (`world` -> `rover_body`; roll about x), twist in W; measurement noise applied '
          'here'),
    Topic('/probe/wrench', 'geometry_msgs/WrenchStamped', PLANT, (ARM, RECORDER), '100 Hz', 'reliable',
          'wrench the pipe exerts on the probe, in `probe_tip`'),
    Topic('/plant/truth', 'std_msgs/Float64MultiArray (labelled)', PLANT, _SERIES, '100 Hz', 'series',
          'ground truth for metrics, fields below'),
    Topic('/rover/wheel_torques', 'sensor_msgs/JointState', MPC, (PLANT, ARM, RECORDER), '100 Hz', 'requests',
          'names `wheel_1`, `wheel_2` (equivalent wheels, +y and -y side of S); effort = tau_w1, tau_w2 '
          '[N m]; velocity = 0 (optional): the brake request, the plant holds the wheels; stamp = the state it '
          'answers'),
    Topic('/mpc/stabilizing_force', 'geometry_msgs/WrenchStamped', MPC, (ARM, RECORDER), '100 Hz',
          'requests', 'F_p in `world`: force (0, F_y, F_z) [N] at the CoM, torque.x = moment about the '
          'pipe axis [N m]'),
    Topic('/mpc/status', 'std_msgs/Float64MultiArray (labelled)', MPC, _SERIES, '100 Hz', 'series',
          'fields below'),
    Topic('/arm/joint_torques', 'sensor_msgs/JointState', ARM, (PLANT, RECORDER), '100 Hz', 'reliable',
          'names `arm_joint_1..21`; effort [N m]; stamp = the state it answers'),
    Topic('/arm/status', 'std_msgs/Float64MultiArray (labelled)', ARM, _SERIES, '100 Hz', 'series',
          'fields below'),
    Topic('/planner/ee_trajectory', 'trajectory_msgs/MultiDOFJointTrajectory', PLANNER, (ARM, RECORDER),
          'once', 'latched', 'sampled desired E-E pose/twist/acceleration in W, joint name `probe_tip`'),
    Topic('/planner/path', 'nav_msgs/Path', PLANNER, (RECORDER,), 'once', 'latched', 'waypoints in W'),
    Topic('/launcher/start', 'std_msgs/Empty', LAUNCHER, (PLANT,), 'once', 'latched',
          'the launcher saw the whole graph connected: the plant may take its first step'),
    Topic('/diagnostics', 'diagnostic_msgs/DiagnosticArray', 'every node', (LAUNCHER, RECORDER, BRIDGE),
          '1 Hz and on change', 'reliable', 'OK / WARN (degraded, safe behaviour) / ERROR, with '
          'key-values'),
)


def topic(name: str) -> Topic:
    for t in TOPICS:
        if t.name == name:
            return t
    raise KeyError(name)


OBSERVERS = (RECORDER, BRIDGE)


def expected_edges(running: set[str]) -> list[tuple[str, str, str]]:
    """(topic, publisher, subscriber) pairs that must be connected before the first step when
    ``running`` nodes run.

    Topics of a node that is not running (the planner in Case 1) and the 'every node'/'all nodes'
    entries are left out, and so are the observers (recorder, bridge): what they subscribe to is their
    own allow-list, and the run does not wait for them.
    """
    edges = []
    for t in TOPICS:
        if t.publisher not in running:
            continue
        for sub in t.subscribers:
            if sub in running and sub != t.publisher and sub not in OBSERVERS:
                edges.append((t.name, t.publisher, sub))
    return edges


def interface_table() -> str:
    """The Markdown interface table of docs/INTERFACES.md and the README."""
    lines = ['| topic | type | publisher | subscribers | rate | QoS | content |',
             '|---|---|---|---|---|---|---|']
    for t in TOPICS:
        subs = ', '.join(t.subscribers)
        lines.append(f'| `{t.name}` | {t.type} | {t.publisher} | {subs} | {t.rate} | {t.qos} | {t.content} |')
    return '\n'.join(lines)
