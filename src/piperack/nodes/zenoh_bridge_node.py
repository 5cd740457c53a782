"""zenoh_bridge_node: ROS 2 topics -> Zenoh for remote monitoring (zenoh-bridge-ros2dds conventions).

Run: ``zenoh_bridge_node --ros-args --params-file config/zenoh_bridge.yaml``.  Parameters live under
``zenoh_bridge_node.ros__parameters.bridge`` and are loaded strictly into
:class:`piperack.bridge.config.BridgeConfig` before anything starts, so a malformed endpoint, an
invalid regular expression or a missing type ends the process with exit code 2 and a message naming the
parameter.

Threads: the ROS executor runs only callbacks that never wait on Zenoh — a raw subscription callback
counts, downsamples, stamps and appends the CDR bytes to the bounded
:class:`~piperack.bridge.drop_queue.DropQueue` of its route's lane (dropping by ``drop_policy``, and
counting, when full); the samples are taken every ``RECEPTION_BATCH_S`` in the order they arrived
(piperack.nodes.executor, batched reception: no wake-up of the bridge per sample, at most that much more
latency to the remote side).  Each zenoh priority in use has a lane: a queue and a thread making every
Zenoh call of its routes (declarations, tokens, puts with ``CongestionControl.BLOCK``), so a put waiting
on a congested link never holds back a route of another priority (``/diagnostics`` by default).  One
more thread polls connectivity.  Zenoh reconnects by itself to the ``connect`` endpoints after a router restart;
publishers and tokens survive it.  Zenoh -> ROS happens only for the topics that ``zenoh_to_ros`` names.
"""
from __future__ import annotations

import importlib
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import zenoh
import zenoh.ext

from piperack import interface
from piperack.bridge.config import DEFAULT_PRIORITY, PRIORITIES, BridgeConfig, route_priority
from piperack.bridge.drop_queue import DropPolicy, DropQueue
from piperack.bridge.routes import RateLimiter, RouteStats, max_frequency, topic_to_key
from piperack.bridge.session import open_session, session_config
from piperack.bridge.tokens import QosKey, RouteKind, plugin_token, route_token
from piperack.core.config import ConfigError, build, merge, node_parameters

NODE_NAME = 'zenoh_bridge_node'
SECTION = 'bridge'
ZERO_HASH = 'RIHS01_' + '0' * 64
RECEPTION_BATCH_S = 0.02
FLUSH_S = 2.0   # at the stop, how long a lane may take to put what is queued
CONNECTIVITY_PERIOD_S = 0.5
PRIORITY = {name: getattr(zenoh.Priority, name.upper()) for name in PRIORITIES}


# ----------------------------------------------------------------------------------- configuration
def params_files(argv: list[str]) -> list[str]:
    """The ``--params-file`` arguments after ``--ros-args``, in order."""
    files, in_ros = [], False
    for i, arg in enumerate(argv):
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--' and in_ros:
            in_ros = False
        elif in_ros and arg == '--params-file' and i + 1 < len(argv):
            files.append(argv[i + 1])
    return files


def merged_parameters(files: list[str]) -> dict[str, Any]:
    """This node's parameters (its block over ``/**``) merged over all files, later files winning."""
    params: dict[str, Any] = {}
    for path in files:
        params = merge(params, node_parameters(path, NODE_NAME))
    return params


def load_config(files: list[str]) -> BridgeConfig:
    """Merge the ``bridge`` section of this node (and ``/**``) over all files; defaults if none."""
    params = merged_parameters(files).get(SECTION, {})
    where = f'{", ".join(files) or "defaults"}: {SECTION}'
    config = build(BridgeConfig, params, where)
    for i, (_, ros_type) in enumerate(config.writes_topics):
        try:
            message_class(ros_type)
        except LookupError as exc:
            raise ConfigError(f'{where}.zenoh_to_ros[{i}]: {exc}') from None
    return config


def message_class(ros_type: str) -> type:
    """The Python class of ``pkg/msg/Type``; LookupError if it is not installed."""
    package, _, name = ros_type.split('/')
    try:
        module = importlib.import_module(f'{package}.msg')
    except ImportError:
        raise LookupError(f'type {ros_type!r} not found: no Python module {package}.msg') from None
    cls = getattr(module, name, None)
    if cls is None:
        raise LookupError(f'type {ros_type!r} not found: {package}.msg has no {name}')
    return cls


def rihs01_from_typestore(ros_type: str) -> str | None:
    """RIHS01 hash of a Jazzy type from the rosbags typestore (same value as rosidl's), None if unknown."""
    from rosbags.typesys import Stores, get_typestore
    try:
        return get_typestore(Stores.ROS2_JAZZY).hash_rihs01(ros_type)
    except KeyError:
        return None


# -------------------------------------------------------------------------------------------- routes
@dataclass
class Route:
    """One forwarded topic.  ``stats`` counters are written by one thread each (no lock needed)."""
    kind: RouteKind  # 'MP' (ROS -> Zenoh) or 'MS' (Zenoh -> ROS)
    topic: str
    ros_type: str
    key: str
    qos: QosKey
    limiter: RateLimiter
    priority: str = DEFAULT_PRIORITY  # its lane (PRIORITIES)
    stats: RouteStats = field(default_factory=RouteStats)
    announced: bool = True
    ros_handle: Any = None  # the rclpy subscription or publisher


Item = tuple[Route, bytes, zenoh.Timestamp]  # a sample to put: its route, CDR bytes, reception time


class Lane(threading.Thread):
    """One zenoh priority's bounded queue and the thread that makes its routes' Zenoh calls
    (declarations, tokens, puts), so that a put waiting on a congested link holds back only the routes
    of its own priority: the alarms' lane never waits behind data."""

    def __init__(self, session: zenoh.Session, priority: str, capacity: int, policy: DropPolicy,
                 errors: deque[str]) -> None:
        super().__init__(name=f'zenoh-{priority}', daemon=True)
        self.session = session
        self.priority = priority
        self.queue: DropQueue[Item] = DropQueue(capacity, policy)
        self.errors = errors
        self.stop_event = threading.Event()
        self.zid = str(session.zid())
        self.in_flight = 0  # samples taken from the queue whose put has not returned yet
        self._publishers: dict[str, zenoh.Publisher | zenoh.ext.AdvancedPublisher] = {}
        self._tokens: dict[str, zenoh.LivelinessToken] = {}

    def run(self) -> None:
        # Stopped (close), it still puts what is queued: the last samples of a run reach the remote side.
        while not (self.stop_event.is_set() and not len(self.queue)):
            control, data = self.queue.get(timeout=0.1)
            try:
                if control is not None:
                    self._handle(*control)  # type: ignore[misc]
                elif data is not None:
                    route, payload, stamp = data
                    self.in_flight = 1
                    self._publishers[route.topic].put(payload, timestamp=stamp)
                    route.stats.forwarded += 1
            except (zenoh.ZError, KeyError) as exc:
                # one failing route (e.g. its declaration was refused) must not stop the others
                failed = control[1] if control is not None else data[0]  # type: ignore[index]
                self.errors.append(f'{failed.topic}: {exc}')
                print(f'{NODE_NAME}: zenoh error: {self.errors[-1]}', file=sys.stderr, flush=True)
            finally:
                self.in_flight = 0

    def _handle(self, action: str, route: Route) -> None:
        if action == 'declare' and route.kind == 'MP':
            # BLOCK: zenoh never drops a sample silently on a congested link; the bridge's own queue
            # drops by policy and counts.  A put cannot wait for ever: with no route it returns at once,
            # and a link whose queue stays full for zenoh's block/wait_before_close (5 s) is closed.
            options = {'encoding': zenoh.Encoding.APPLICATION_CDR,
                       'congestion_control': zenoh.CongestionControl.BLOCK,
                       'priority': PRIORITY[self.priority],
                       # above data: sent at once, not batched with what follows (latency of alarms)
                       'express': PRIORITIES.index(self.priority) < PRIORITIES.index(DEFAULT_PRIORITY)}
            if route.qos.durability == 'transient_local':
                # late joiners query this cache, as zenoh-bridge-ros2dds serves TRANSIENT_LOCAL writers
                self._publishers[route.topic] = zenoh.ext.declare_advanced_publisher(
                    self.session, route.key, cache=zenoh.ext.CacheConfig(route.qos.depth),
                    publisher_detection=True, **options)
            else:
                self._publishers[route.topic] = self.session.declare_publisher(route.key, **options)
        if action in ('declare', 'announce'):
            token = route_token(route.kind, self.zid, route.key, route.ros_type, route.qos)
            self._tokens[route.topic] = self.session.liveliness().declare_token(token)
        elif action == 'retire' and route.topic in self._tokens:
            self._tokens.pop(route.topic).undeclare()

    def close(self) -> None:
        """Stop once what is queued has been put, waiting at most FLUSH_S (a put may wait on a congested
        link), then withdraw the routes' tokens."""
        self.stop_event.set()
        self.join(timeout=FLUSH_S)
        for token in self._tokens.values():
            token.undeclare()


class ZenohWorker(threading.Thread):
    """The bridge's lanes (one per priority in use, see :attr:`BridgeConfig.lanes`), its own liveliness
    token, and the session's connectivity, polled every ``CONNECTIVITY_PERIOD_S`` by this thread."""

    def __init__(self, session: zenoh.Session, config: BridgeConfig) -> None:
        super().__init__(name='zenoh-connectivity', daemon=True)
        self.session = session
        self.stop_event = threading.Event()
        self.zid = str(session.zid())
        self.errors: deque[str] = deque(maxlen=10)
        self.lanes = {p: Lane(session, p, config.queue_size, config.drop_policy, self.errors)
                      for p in config.lanes}
        self.routers: tuple[str, ...] = ()
        self.peers: tuple[str, ...] = ()
        self._own_token = session.liveliness().declare_token(plugin_token(self.zid))

    def start(self) -> None:
        for lane in self.lanes.values():
            lane.start()
        super().start()

    def run(self) -> None:
        while not self.stop_event.wait(CONNECTIVITY_PERIOD_S):
            info = self.session.info
            self.routers = tuple(str(z) for z in info.routers_zid())
            self.peers = tuple(str(z) for z in info.peers_zid())

    def close(self) -> None:
        self.stop_event.set()
        for lane in self.lanes.values():
            lane.close()
        self.join(timeout=2.0)
        self._own_token.undeclare()


def reader_qos(infos: list[Any], depth: int) -> QosKey:
    """QoS of the bridge's reader for a topic's publishers (as the plugin adapts a discovered writer's):
    reliable unless a publisher is best effort, transient local only if every publisher is."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    hashes = {str(i.topic_type_hash) for i in infos} - {ZERO_HASH}
    return QosKey('reliable' if reliable else 'best_effort', 'transient_local' if latched else 'volatile',
                  'keep_last', depth, type_hash=min(hashes) if hashes else None)


def rclpy_qos(qos: QosKey) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=qos.depth,
        reliability=ReliabilityPolicy.RELIABLE if qos.reliability == 'reliable' else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if qos.durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE))


# ---------------------------------------------------------------------------------------------- node
def make_node(config: BridgeConfig, session: zenoh.Session) -> Any:
    """Build the rclpy node (rclpy must be initialised)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node

    class ZenohBridgeNode(Node):
        def __init__(self) -> None:
            super().__init__(NODE_NAME)
            self.config = config
            self.filter = config.topic_filter
            self.rate_limits = config.rate_limits
            self.priority_rules = config.priority_rules
            self.worker = ZenohWorker(session, config)
            self.routes: dict[str, Route] = {}
            self.unusable: dict[str, str] = {}  # topic -> why it is not forwarded (reported, not fatal)
            self.writes = dict(config.writes_topics)
            self._zenoh_subscribers = []
            self.fixed: dict[str, str] = {}            # key-values of every status (its scheduling)
            self.notice: tuple[int, str] | None = None  # a process-level report (scheduling), shown when OK
            self.diagnostics = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, 10)
            for topic, ros_type in config.writes_topics:
                self._add_zenoh_to_ros(topic, ros_type)
            self.worker.start()
            steady = Clock(clock_type=ClockType.STEADY_TIME)  # graph scans must not wait for sim time
            self.create_timer(config.discovery_period, self.discover, clock=steady)
            self.create_timer(config.diagnostics_period, self.publish_diagnostics, clock=steady)
            self.get_logger().info(
                f'zid {self.worker.zid}, mode {config.mode}, listen {list(config.listen)}, '
                f'connect {list(config.connect)}, namespace {config.namespace}')
            self.discover()

        def _add_zenoh_to_ros(self, topic: str, ros_type: str) -> None:
            qos = QosKey('reliable', 'volatile', 'keep_last', 10, type_hash=rihs01_from_typestore(ros_type))
            publisher = self.create_publisher(message_class(ros_type), topic, rclpy_qos(qos))
            route = Route('MS', topic, ros_type, topic_to_key(config.namespace, topic), qos,
                          RateLimiter(None), ros_handle=publisher)

            def on_sample(sample: zenoh.Sample, route: Route = route) -> None:
                # zenoh's thread: rclpy publish does not wait on the executor
                route.stats.received += 1
                route.ros_handle.publish(sample.payload.to_bytes())
                route.stats.forwarded += 1

            self._zenoh_subscribers.append(session.declare_subscriber(route.key, on_sample))
            self.routes[topic] = route
            self.worker.lanes[route.priority].queue.put_control(('declare', route))

        def discover(self) -> None:
            for topic, types in self.get_topic_names_and_types():
                if topic in self.writes or not self.filter.selects(topic):
                    continue
                infos = self.get_publishers_info_by_topic(topic)
                route = self.routes.get(topic)
                if route is not None:
                    if bool(infos) != route.announced:
                        route.announced = bool(infos)
                        self.worker.lanes[route.priority].queue.put_control(
                            ('announce' if infos else 'retire', route))
                    continue
                if not infos or topic in self.unusable:
                    continue
                if len(types) != 1:
                    self._unusable(topic, f'published with several types {types}')
                    continue
                try:
                    cls = message_class(types[0])
                except LookupError as exc:
                    self._unusable(topic, str(exc))
                    continue
                self._add_ros_to_zenoh(topic, types[0], cls, infos)

        def _unusable(self, topic: str, why: str) -> None:
            self.unusable[topic] = why
            self.get_logger().warning(f'{topic} not forwarded: {why}')

        def _add_ros_to_zenoh(self, topic: str, ros_type: str, cls: type, infos: list[Any]) -> None:
            qos = reader_qos(infos, config.subscription_depth)
            if qos.type_hash is None:
                qos = QosKey(qos.reliability, qos.durability, qos.history, qos.depth,
                             type_hash=rihs01_from_typestore(ros_type))
            route = Route('MP', topic, ros_type, topic_to_key(config.namespace, topic), qos,
                          RateLimiter(max_frequency(self.rate_limits, topic)),
                          priority=route_priority(self.priority_rules, topic))
            queue = self.worker.lanes[route.priority].queue

            def on_message(data: bytes, route: Route = route) -> None:
                route.stats.received += 1
                if not route.limiter.admit(time.monotonic()):
                    route.stats.downsampled += 1
                    return
                # stamped on reception (zenoh's clock, not waiting on zenoh): the remote side's latency
                # then includes the time the sample waited in its lane
                dropped = queue.put((route, data, session.new_timestamp()))
                if dropped is not None:
                    dropped[0].stats.dropped += 1  # maybe another route's sample (policy 'oldest')

            route.ros_handle = self.create_subscription(cls, topic, on_message, rclpy_qos(qos), raw=True)
            self.routes[topic] = route
            queue.put_control(('declare', route))
            self.get_logger().info(f'route {topic} [{ros_type}] -> {route.key} ({route.priority})')

        def publish_diagnostics(self) -> None:
            worker = self.worker
            connected = bool(worker.routers or worker.peers)
            drops = sum(r.stats.dropped for r in self.routes.values())
            level = DiagnosticStatus.OK
            message = 'forwarding'
            if config.connect and not connected:
                level, message = DiagnosticStatus.WARN, 'not connected to any router or peer (retrying)'
            elif drops:
                level, message = DiagnosticStatus.WARN, (f'{drops} samples dropped (queue full, drop '
                                                         f'{config.drop_policy})')
            if worker.errors:
                level, message = DiagnosticStatus.ERROR, f'zenoh error: {worker.errors[-1]}'
            if self.notice is not None and self.notice[0] > level:
                level, message = self.notice
            values = {**self.fixed, 'zid': worker.zid, 'mode': config.mode, 'listen': ' '.join(config.listen),
                      'connect': ' '.join(config.connect), 'routers': ' '.join(worker.routers),
                      'peers': ' '.join(worker.peers),
                      'queue_length': str(sum(len(lane.queue) for lane in worker.lanes.values())),
                      'queue_capacity': str(config.queue_size), 'drop_policy': config.drop_policy,
                      'dropped': str(drops)}
            values.update({f'queue {p}': str(len(lane.queue) + lane.in_flight) for p, lane in worker.lanes.items()})
            values.update({f'not_forwarded {t}': why for t, why in self.unusable.items()})
            statuses = [DiagnosticStatus(level=level, name=NODE_NAME, message=message, hardware_id=worker.zid,
                                         values=[KeyValue(key=k, value=v) for k, v in values.items()])]
            for route in self.routes.values():
                stats = route.stats.as_dict()
                statuses.append(DiagnosticStatus(
                    level=DiagnosticStatus.WARN if route.stats.dropped else DiagnosticStatus.OK,
                    name=f'{NODE_NAME}: {route.topic}', hardware_id=worker.zid,
                    message=f'{"ROS -> Zenoh" if route.kind == "MP" else "Zenoh -> ROS"} {route.key}',
                    values=[KeyValue(key='type', value=route.ros_type), KeyValue(key='key', value=route.key),
                            KeyValue(key='priority', value=route.priority)]
                    + [KeyValue(key=k, value=str(v)) for k, v in stats.items()]))
            msg = DiagnosticArray(status=statuses)
            msg.header.stamp = self.get_clock().now().to_msg()
            self.diagnostics.publish(msg)

        def report(self, level: str, message: str) -> None:
            """A process-level status (piperack.nodes.common.schedule_process): logged, and the node's
            status while nothing worse is to be said."""
            code = {'WARN': DiagnosticStatus.WARN, 'ERROR': DiagnosticStatus.ERROR}.get(level, DiagnosticStatus.OK)
            (self.get_logger().error if code == DiagnosticStatus.ERROR else self.get_logger().warning)(message)
            self.notice = (code, message)
            self.publish_diagnostics()

        def close(self) -> None:
            for subscriber in self._zenoh_subscribers:
                subscriber.undeclare()
            self.worker.close()

    return ZenohBridgeNode()


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    try:
        config = load_config(params_files(argv))
        session = open_session(session_config(
            config.mode, config.listen if config.mode == 'peer' else (), config.connect,
            config.reconnect_period, config.zenoh_config, config.connect_timeout))
    except (ConfigError, ValueError) as exc:
        print(f'{NODE_NAME}: configuration error: {exc}', file=sys.stderr)
        return 2

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from piperack.nodes.common import join_domain, schedule_process
    from piperack.nodes.executor import LeanExecutor
    from piperack.runtime.parent import leave_within

    # SIGINT/SIGTERM only set a flag (before join_domain: it asks for SIGTERM at the launcher's exit): rclpy's
    # own handlers would shut the context down at once, and the samples received but not yet taken (a
    # reception batch) and those queued for Zenoh, a run's last ones among them, would be lost.
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if not join_domain(argv, signal_handler_options=SignalHandlerOptions.NO):
        session.close()
        return 0
    node = None
    try:
        node = make_node(config, session)
        files = params_files(argv)
        schedule_process(NODE_NAME, merged_parameters(files).get('run'), f'{", ".join(files)}: {NODE_NAME}.run',
                         node.report, node.get_logger(), node.fixed)
        executor = LeanExecutor(batch_period_s=RECEPTION_BATCH_S)
        executor.add_node(node)
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        executor.drain()   # what arrived before the signal is forwarded too
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        leave_within()   # a teardown that hangs must not leave the bridge running (piperack.runtime.parent)
        if node is not None:
            node.close()
            node.destroy_node()
        session.close()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
