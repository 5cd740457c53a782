"""The interface contract of a piperack run: node names, topics, QoS and the run parameters.

The bottom layer every other one imports (nodes, launcher, bag tools, bridge, benchmarks), pure: no
rclpy.  Topic names are RELATIVE (``joint_states``): a node resolves them in its namespace, so a run
started with ``--namespace robot1`` has every topic under ``/robot1/`` and a run without one under
``/``.  :data:`TOPICS` is the single source of the interface table: docs/INTERFACES.md carries
:func:`interface_table` verbatim (a test checks it), the launcher checks the running graph
against it, and the plant waits for the subscriptions it lists before its first step.  QoS profiles
are :class:`QosSpec` values here; ``piperack.nodes.common`` turns them into rclpy profiles.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

PLANT = 'plant_node'
MPC = 'mpc_node'
ARM = 'arm_controller_node'
PLANNER = 'planner_node'
RECORDER = 'recorder_node'
BRIDGE = 'zenoh_bridge_node'
FOXGLOVE = 'foxglove_node'
LAUNCHER = 'piperack_launcher'

# Node name -> Python module with main(); started in this order, stopped in reverse.
NODE_MODULES: dict[str, str] = {
    PLANNER: 'piperack.nodes.planner_node',
    MPC: 'piperack.nodes.mpc_node',
    ARM: 'piperack.nodes.arm_controller_node',
    RECORDER: 'piperack.nodes.recorder_node',
    BRIDGE: 'piperack.nodes.zenoh_bridge_node',
    FOXGLOVE: 'piperack.nodes.foxglove_node',
    PLANT: 'piperack.nodes.plant_node',
}
REQUIRED_NODES = (PLANT, MPC, ARM)
# The nodes whose ROS 2 parameters the live view offers (``--allow-parameters``, docs/VIEWING.md).
PARAMETER_NODES = (PLANNER, MPC, ARM, PLANT)
# The nodes whose periods are the control loop: real-time scheduled in a realtime run.
CONTROL_PATH = (PLANT, MPC, ARM)

# Topic names (relative), one constant each: a typo is a NameError, not a silent unmatched topic.
CLOCK = 'clock'
JOINT_STATES = 'joint_states'
ODOM = 'rover/odom'
PROBE_WRENCH = 'probe/wrench'
TRUTH = 'plant/truth'
WHEEL_TORQUES = 'rover/wheel_torques'
STABILIZING_FORCE = 'mpc/stabilizing_force'
MPC_STATUS = 'mpc/status'
ARM_TORQUES = 'arm/joint_torques'
ARM_STATUS = 'arm/status'
EE_TRAJECTORY = 'planner/ee_trajectory'
PLANNER_PATH = 'planner/path'
START = 'launcher/start'
DIAGNOSTICS = 'diagnostics'
# rcl's parameter events (rcl_interfaces/msg/ParameterEvent): an ABSOLUTE name, the same topic in every
# namespace, published by every node (docs/INTERFACES.md, below the table).
PARAMETER_EVENTS = '/parameter_events'


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as plain data: reliability, durability and KEEP_LAST depth."""

    reliable: bool
    transient_local: bool
    depth: int


# docs/INTERFACES.md: "reliable", "requests", "latched" and "series".  A reliable KEEP_LAST writer drops
# a sample not yet acknowledged by a reader once ``depth`` newer ones follow it: 100 (1 s of a 100 Hz
# stream) covers an observer (recorder, bridge) held off its CPU by the real-time control path, which a
# depth of 10 did not (the bag of a realtime run lost samples of every 100 Hz topic).
RELIABLE = QosSpec(reliable=True, transient_local=False, depth=100)
LATCHED = QosSpec(reliable=True, transient_local=True, depth=1)
# The MPC's answers, which the arm controller needs exactly (lockstep: the previous period's): kept by the
# publisher for late-matching readers, so an answer published before DDS has matched the arm controller's
# reader (the start-up race of step 0) still reaches it.
REQUESTS = QosSpec(reliable=True, transient_local=True, depth=100)
# Subscriptions of the state in the controllers: a short history, so a late reader never works through a
# backlog of stale steps (realtime mode).  In lockstep at most two periods' samples per topic are ever
# outstanding (the plant publishes the state of t_(k+1) once it has the answers to t_(k-1)), so nothing
# is lost.
STATE = QosSpec(reliable=True, transient_local=False, depth=2)
# Time series the summary is computed from (plant/truth, mpc/status, arm/status): a deeper history so a
# busy reader (launcher, recorder) loses no sample: 10 s of a 100 Hz series (at 200, a launcher held off
# its CPU by a loaded machine lost truth samples of a realtime run).
SERIES = QosSpec(reliable=True, transient_local=False, depth=1000)
QOS_BY_NAME = {'reliable': RELIABLE, 'requests': REQUESTS, 'latched': LATCHED, 'series': SERIES}


def check_namespace(namespace: str) -> str:
    """The run's namespace as ROS spells it: ``''`` (the root) or ``'/robot1'`` (``robot1`` is taken as
    ``/robot1``); ValueError for anything that is not a ROS name."""
    ns = namespace.strip('/')
    if not ns:
        return ''
    for part in ns.split('/'):
        if not part or not (part[0].isalpha() or part[0] == '_') or not all(c.isalnum() or c == '_' for c in part):
            raise ValueError(f'namespace {namespace!r}: each part must be a ROS name (letters, digits, _; '
                             f'not starting with a digit), e.g. robot1 or site_a/robot1')
    return '/' + ns


def relative(full_name: str, namespace: str) -> str | None:
    """The contract name of full topic name ``full_name`` in ``namespace`` (``/robot1/joint_states`` in
    ``/robot1`` -> ``joint_states``), or None if the topic is not under it."""
    prefix = check_namespace(namespace) + '/'
    return full_name[len(prefix):] if full_name.startswith(prefix) else None


def resolve(name: str, namespace: str = '') -> str:
    """The absolute ROS name of relative topic ``name`` in ``namespace`` (``''`` or ``'/'``: the root;
    ``'robot1'`` and ``'/robot1'`` alike)."""
    ns = namespace.strip('/')
    return f'/{ns}/{name}' if ns else f'/{name}'


@dataclass(frozen=True)
class RealtimePriorities:
    """SCHED_FIFO (or RR) priority of each control-path node in a realtime run (1..99; higher runs
    first).  docs/SYSTEM.md, "Real-time scheduling", has the measurements behind the defaults."""

    plant_node: int = 50
    mpc_node: int = 50
    arm_controller_node: int = 50

    def of(self, node: str) -> int | None:
        """The priority of ``node``, None for a node outside the control path."""
        return getattr(self, node, None) if node in CONTROL_PATH else None

    def validate(self) -> None:
        for node in CONTROL_PATH:
            if not 1 <= getattr(self, node) <= 99:
                raise ValueError(f'priorities.{node}: must be in 1..99, got {getattr(self, node)}')


@dataclass(frozen=True)
class RealtimeScheduling:
    """``run.realtime``: how the processes of a realtime run are scheduled (piperack.runtime.scheduling).

    ``policy``: ``fifo`` (default), ``rr``, or ``other`` (SCHED_OTHER: every process at normal
    scheduling, as a lockstep run always is).  The control path (:data:`CONTROL_PATH`) runs under it at ``priorities``,
    with its memory locked (``lock_memory``) and the garbage collector's start-up objects frozen
    (``freeze_gc``); ``rt_time_limit_s`` is the RLIMIT_RTTIME of those processes (CPU without a blocking
    call before SIGXCPU demotes the process; the kernel kills it at 3x).  Every other node of the run
    and the launcher run at nice ``observer_nice`` (-20..19): above other normal processes, below the
    control path.  ``manage_overruns``: a period that ends late moves the plant's wall-clock schedule
    on from its end instead of being caught up (piperack.runtime.schedule.WallClockSchedule).
    """

    policy: Literal['fifo', 'rr', 'other'] = 'fifo'
    priorities: RealtimePriorities = RealtimePriorities()
    lock_memory: bool = True
    freeze_gc: bool = True
    rt_time_limit_s: float = 1.0
    observer_nice: int = -10
    manage_overruns: bool = True

    def validate(self) -> None:
        if not 0.01 <= self.rt_time_limit_s <= 60.0:
            raise ValueError(f'rt_time_limit_s: must be in 0.01..60 s, got {self.rt_time_limit_s}')
        if not -20 <= self.observer_nice <= 19:
            raise ValueError(f'observer_nice: must be in -20..19, got {self.observer_nice}')


@dataclass(frozen=True)
class RunParams:
    """The ``run`` section (``/**``): how long the run is and how time advances.

    ``lockstep_timeout_s``: wall time the plant waits for the commands of one step before it reports a
    timeout and applies its watchdog (last command, then safe default).  ``startup_timeout_s``: wall
    time for the graph to connect.  ``nodes``: the nodes of the run, filled in by the launcher (the
    plant waits for their subscriptions before step 0).  ``command_delay_periods``: 1 (default) if
    step k applies the commands answering the state of t_(k-1), 0 if those answering t_k
    (piperack.runtime.schedule).  ``realtime``: the scheduling of a realtime run's processes
    (:class:`RealtimeScheduling`; unused in lockstep).  ``world_dir``: the run's world, filled in by the
    launcher (RUN_DIR/world: the scenario's description and the URDFs generated from it, the cached
    whole-arm reference; piperack.resources.world_files); empty: the package's config/robot.yaml and urdf/.
    ``changes``: live parameter changes scheduled at sim times, ``T:section.key=VALUE`` each
    (piperack.core.parameters; ``piperack run --set-at`` appends to it): each node applies those of its
    own parameters at the first step at or after T.
    """

    duration: float
    mode: Literal['lockstep', 'realtime'] = 'lockstep'
    lockstep_timeout_s: float = 2.0
    startup_timeout_s: float = 60.0
    nodes: tuple[str, ...] = ()
    command_delay_periods: int = 1
    realtime: RealtimeScheduling = RealtimeScheduling()
    world_dir: str = ''
    changes: tuple[str, ...] = ()

    def validate(self) -> None:
        if self.duration <= 0.0:
            raise ValueError(f'duration: must be > 0, got {self.duration}')
        if self.lockstep_timeout_s <= 0.0 or self.startup_timeout_s <= 0.0:
            raise ValueError('lockstep_timeout_s and startup_timeout_s must be > 0')
        if self.command_delay_periods not in (0, 1):
            raise ValueError(f'command_delay_periods: must be 0 or 1, got {self.command_delay_periods}')


@dataclass(frozen=True)
class Topic:
    """One row of the contract: relative name, message type, publisher, subscribers, rate, QoS name,
    content."""

    name: str
    type: str
    publisher: str
    subscribers: tuple[str, ...]
    rate: str
    qos: str
    content: str

    @property
    def qos_spec(self) -> QosSpec:
        return QOS_BY_NAME[self.qos]


_SERIES = (LAUNCHER, RECORDER)
TOPICS: tuple[Topic, ...] = (
    Topic('clock', 'rosgraph_msgs/Clock', PLANT, ('all nodes',),
          'every control period (100 Hz sim)', 'reliable', 'sim time (every node runs on it)'),
    Topic('joint_states', 'sensor_msgs/JointState', PLANT, (MPC, ARM, RECORDER), '100 Hz', 'reliable',
          'names `arm_joint_1..21`, `wheel_1_front`, `wheel_1_rear`, `wheel_2_front`, `wheel_2_rear`; '
          'position [rad], velocity [rad/s], effort = applied torque [N m]'),
    Topic('rover/odom', 'nav_msgs/Odometry', PLANT, (MPC, ARM, RECORDER), '100 Hz', 'reliable',
          'pose of S in W (`world` -> `rover_body`; roll about x), twist in W; measurement noise applied '
          'here'),
    Topic('probe/wrench', 'geometry_msgs/WrenchStamped', PLANT, (ARM, RECORDER), '100 Hz', 'reliable',
          'wrench the pipe exerts on the probe, in `probe_tip`'),
    Topic('plant/truth', 'std_msgs/Float64MultiArray (labelled)', PLANT, _SERIES, '100 Hz', 'series',
          'ground truth for metrics, fields below'),
    Topic('rover/wheel_torques', 'sensor_msgs/JointState', MPC, (PLANT, ARM, RECORDER), '100 Hz', 'requests',
          'names `wheel_1`, `wheel_2` (equivalent wheels, +y and -y side of S); effort = tau_w1, tau_w2 '
          '[N m]; velocity = 0 (optional): the brake request, the plant holds the wheels; stamp = the state it '
          'answers'),
    Topic('mpc/stabilizing_force', 'geometry_msgs/WrenchStamped', MPC, (ARM, RECORDER), '100 Hz',
          'requests', 'F_p in `world`: force (0, F_y, F_z) [N] at the CoM, torque.x = moment about the '
          'pipe axis [N m]'),
    Topic('mpc/status', 'std_msgs/Float64MultiArray (labelled)', MPC, _SERIES, '100 Hz', 'series',
          'fields below'),
    Topic('arm/joint_torques', 'sensor_msgs/JointState', ARM, (PLANT, RECORDER), '100 Hz', 'reliable',
          'names `arm_joint_1..21`; effort [N m]; stamp = the state it answers'),
    Topic('arm/status', 'std_msgs/Float64MultiArray (labelled)', ARM, _SERIES, '100 Hz', 'series',
          'fields below'),
    Topic('planner/ee_trajectory', 'trajectory_msgs/MultiDOFJointTrajectory', PLANNER, (ARM, RECORDER),
          'once', 'latched', 'sampled desired E-E pose/twist/acceleration in W, joint name `probe_tip`'),
    Topic('planner/path', 'nav_msgs/Path', PLANNER, (RECORDER,), 'once', 'latched', 'waypoints in W'),
    Topic('launcher/start', 'std_msgs/Empty', LAUNCHER, (PLANT,), 'once', 'latched',
          'the launcher saw the whole graph connected: the plant may take its first step'),
    Topic('diagnostics', 'diagnostic_msgs/DiagnosticArray', 'every node', (LAUNCHER, RECORDER, BRIDGE),
          '1 Hz and on change', 'reliable', 'OK / WARN (degraded, safe behaviour) / ERROR, with '
          'key-values'),
)


def topic(name: str) -> Topic:
    """The contract entry of topic ``name`` (relative, e.g. ``'joint_states'``)."""
    for t in TOPICS:
        if t.name == name:
            return t
    raise KeyError(name)


OBSERVERS = (RECORDER, BRIDGE, FOXGLOVE)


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
    """The Markdown interface table of docs/INTERFACES.md."""
    lines = ['| topic | type | publisher | subscribers | rate | QoS | content |',
             '|---|---|---|---|---|---|---|']
    for t in TOPICS:
        subs = ', '.join(t.subscribers)
        lines.append(f'| `/{t.name}` | {t.type} | {t.publisher} | {subs} | {t.rate} | {t.qos} | {t.content} |')
    return '\n'.join(lines)
