"""recorder_node: records allow-listed topics into a rosbag2 bag (version 9, MCAP) through rosbags.

Parameters (ROS 2, ``recorder_node: ros__parameters``):
  ``bag_path`` (str, required): the bag directory to create; an existing path is refused.
  ``topics`` (str): regular expression of the topic names to record, relative to the node's namespace
  (``re.fullmatch`` on ``joint_states`` for ``/robot1/joint_states`` in ``/robot1``); default every
  contract topic of docs/INTERFACES.md, clock, diagnostics and ``parameter_events``: rcl's
  ``/parameter_events``, absolute (the same topic in every namespace), matched as ``parameter_events``;
  under a namespace only the events of its nodes are kept.
  ``discovery_period_s`` (float, 0.5): how often the graph is searched for new topics (wall time).
  ``scenario``, ``overrides`` (JSON text), ``seed``: the run's identity, stored in the bag's custom data.
  ``viewer`` (bool, true): also write what a 3D viewer needs (``robot_description``, ``tf_static``, ``tf``,
  ``rack/markers``, ``rack/probe_force``: piperack.bag.viewer), made from the recorded joint states,
  odometry, wrench and path; ``urdf`` (str): the robot's URDF for it (default: the one the plant loads,
  of the run's world ``run.world_dir``, whose rack it draws too).

Subscriptions are ``raw=True`` (CDR bytes, no deserialisation) with the QoS the publishers offer
(transient-local when every publisher is, so latched plans are caught; best-effort when any
publisher is) and a deep history; the publishers' offered profiles are recorded.  Receive stamps
are sim time (the latest /clock; see piperack.bag.recorder, which also owns the 1 s flush policy).
Drops are counted two ways, shown on /diagnostics and stored in the bag's custom data at close:
message-lost events of the middleware (``messages_lost``) and gaps in the publication sequence
numbers of single-publisher topics (``sequence_gaps``, piperack.bag.recorder.SequenceGaps: a reliable
writer overwriting unacknowledged samples raises no event).  SIGINT/SIGTERM close the bag.

``/parameter_events``: every event of the run's nodes is recorded, the declarations of their start-up
(``new_parameters``) included, when they come after the recorder matched the node (a node declaring
before is not in the bag: the topic is volatile); ``piperack analyze`` takes the declarations as the
values known before a change and marks only the changes (``changed_parameters``).
"""
from __future__ import annotations

import json
import re
import signal
import threading

import rclpy
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions

from piperack import interface
from piperack.bag.recorder import BagRecorder, SequenceGaps, message_class, qos_profile
from piperack.bag.viewer import BagViewer, viewer_stream
from piperack.core.config import ConfigError
from piperack.nodes.common import PiperackNode, join_domain, spin_node, started
from piperack.nodes.executor import LeanExecutor

# Every contract topic, plus any topic added later under the contract's namespaces.
# Contract names, relative to the recorder's namespace (a run under /robot1 records /robot1/...).
DEFAULT_TOPICS = r'(clock|diagnostics|joint_states|parameter_events|(rover|probe|plant|mpc|arm|planner)/.+)'
EVENTS_NAME = 'parameter_events'   # how the topic list names the absolute /parameter_events
SUBSCRIPTION_DEPTH = 1000
# Batched reception (piperack.nodes.executor): the samples of 50 ms taken at once, in the order they
# arrived, so each keeps the sim time of the /clock received before it.
RECEPTION_BATCH_S = 0.05


def _ns(duration) -> int:
    return int(duration.nanoseconds)


class RecorderNode(PiperackNode):
    reception_batch_s = RECEPTION_BATCH_S

    def __init__(self) -> None:
        super().__init__('recorder_node')
        params = {n: p.value for n, p in self.get_parameters_by_prefix('').items()}
        bag_path = params.get('bag_path')
        if not bag_path:
            raise ConfigError('recorder_node: parameter "bag_path" is required')
        self._pattern = re.compile(str(params.get('topics', DEFAULT_TOPICS)))
        custom = {k: str(params[k]) for k in ('scenario', 'seed') if k in params}
        if 'overrides' in params:
            custom['overrides'] = json.dumps(json.loads(str(params['overrides'])))
        self.recorder = BagRecorder(bag_path, custom_data=custom)
        stream = viewer_stream(params.get('urdf') or None, params.get('run.world_dir', ''))
        self.viewer = BagViewer(self.recorder, stream, self.get_namespace()) if params.get('viewer', True) else None
        self.viewer_error = ''
        self.lost = 0
        self.gaps = SequenceGaps()
        self._single_publisher: set[str] = set()
        self._recorded: dict[str, object] = {}
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(params.get('discovery_period_s', 0.5)), self.discover, clock=steady)
        self.create_timer(0.1, self._flush, clock=steady)
        self.create_timer(1.0, self._report, clock=steady)
        self.discover()

    def _offered(self, topic: str):
        infos = self.get_publishers_info_by_topic(topic)
        profiles = [qos_profile(int(i.qos_profile.history), i.qos_profile.depth, int(i.qos_profile.reliability),
                                int(i.qos_profile.durability), deadline_ns=_ns(i.qos_profile.deadline),
                                lifespan_ns=_ns(i.qos_profile.lifespan),
                                liveliness=int(i.qos_profile.liveliness),
                                liveliness_lease_ns=_ns(i.qos_profile.liveliness_lease_duration))
                    for i in infos]
        return infos, profiles

    def _name(self, topic: str) -> str | None:
        """The name the allow-list matches: the contract name in the namespace; ``parameter_events`` for
        the absolute /parameter_events; None for a topic outside the namespace."""
        return EVENTS_NAME if topic == interface.PARAMETER_EVENTS else interface.relative(topic, self.get_namespace())

    def _of_this_run(self, data: bytes) -> bool:
        """Whether a /parameter_events sample is of a node in the recorder's namespace (every one at the root)."""
        ns = interface.check_namespace(self.get_namespace())
        return not ns or deserialize_message(data, ParameterEvent).node.startswith(ns + '/')

    def discover(self) -> None:
        """Subscribe to every newly published topic matching the allow-list."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._single_publisher and self.count_publishers(topic) > 1:
                self._single_publisher.discard(topic)
                self.gaps.forget(topic)
            name = self._name(topic)
            if topic in self._recorded or name is None or not self._pattern.fullmatch(name):
                continue
            infos, offered = self._offered(topic)
            if not infos:
                continue
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
                             reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            msgtype = types[0]
            self.recorder.add_topic(topic, msgtype, offered)
            events = SubscriptionEventCallbacks(message_lost=self._on_lost)
            if len(infos) == 1:
                self._single_publisher.add(topic)
            self._recorded[topic] = self.create_subscription(
                message_class(msgtype), topic, lambda data, info, t=topic: self._on_message(t, data, info),
                qos, event_callbacks=events, raw=True)
            self.get_logger().info(f'recording {topic} [{msgtype}]')

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        if topic == interface.PARAMETER_EVENTS and not self._of_this_run(data):
            return
        self.recorder.write(topic, data)
        if self.viewer is not None:
            try:
                self.viewer.feed(topic, data)
            except ValueError as exc:  # joint states that do not match the URDF: the recording goes on
                self.viewer, self.viewer_error = None, f'no viewer topics: {exc}'
                self.diagnostics.report('ERROR', self.viewer_error)
        if topic in self._single_publisher:
            self.gaps.observe(topic, info.get('publication_sequence_number'))

    @property
    def dropped(self) -> int:
        return self.lost + self.gaps.total

    def _on_lost(self, info) -> None:
        self.lost += int(info.total_count_change)

    def _flush(self) -> None:
        self.recorder.poll()

    def _report(self) -> None:
        written = sum(s.written for s in self.recorder.stats.values())
        values = dict(bag=str(self.recorder.path), topics=len(self._recorded), messages=written,
                      lost=self.lost, sequence_gaps=self.gaps.total, checkpoints=self.recorder.checkpoints)
        if self.viewer_error:
            self.diagnostics.report('ERROR', self.viewer_error, **values)
        elif self.dropped:
            self.diagnostics.report('WARN', f'{self.dropped} messages dropped', **values)
        else:
            self.diagnostics.report('OK', 'recording', **values)

    def close(self) -> None:
        written = sum(s.written for s in self.recorder.stats.values())
        self.recorder.set_custom_data('messages_lost', str(self.lost))
        self.recorder.set_custom_data('sequence_gaps', json.dumps(self.gaps.missing, sort_keys=True))
        self.recorder.close()
        self.get_logger().info(f'closed {self.recorder.path}: {written} messages, {self.lost} lost, '
                               f'{self.gaps.total} missing from sequence gaps')

    def run(self, executor: LeanExecutor) -> None:
        """Spin until SIGINT/SIGTERM, then close the bag.  The signals only set a flag (see main()):
        an exception raised inside a checkpoint would leave the MCAP summary half-written."""
        try:
            while not _STOP.is_set():
                executor.spin_once(timeout_sec=0.1)
            executor.drain()  # what arrived before the signal is recorded too
        finally:
            self.close()


_STOP = threading.Event()


def main(args: list[str] | None = None) -> int:
    """rclpy init without its signal handlers (they raise into whatever code runs), our own flag
    for SIGINT and SIGTERM, the shared spin/failure handling, shutdown."""
    for sig in (signal.SIGINT, signal.SIGTERM):   # before join_domain: it asks for SIGTERM at the launcher's exit
        signal.signal(sig, lambda *_: _STOP.set())
    if not join_domain(args, signal_handler_options=SignalHandlerOptions.NO):
        return 0
    try:
        return spin_node(lambda: started(RecorderNode()))
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    raise SystemExit(main())
