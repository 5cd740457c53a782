"""The launcher's own ROS node: watches the graph, /diagnostics and the time series.

It runs in the launcher process on a background executor thread; the supervising main thread reads
its state.  The time series (plant/truth, mpc/status, arm/status) are collected as labelled rows
for piperack.metrics.summarize.  Sim time is the ``t`` of the newest plant/truth sample (the plant
publishes it every period with the state): no /clock subscription, one message fewer per period.
The samples are taken in batches every ``RECEPTION_BATCH_S`` (piperack.nodes.executor, batched
reception): the launcher needs them for the summary, not at once, and a sample taken in a batch costs
no wake-up of this process; a sample's wall time is the middleware's reception time.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_msgs.msg import Empty, Float64MultiArray

from piperack import interface
from piperack.nodes import conversions as cv
from piperack.nodes.common import LATCHED, SERIES
from piperack.nodes.executor import LeanExecutor

SERIES_TOPICS = {'truth': interface.TRUTH, 'mpc': interface.MPC_STATUS, 'arm': interface.ARM_STATUS}
FINISHED = 'finished'
RECEPTION_BATCH_S = 0.05


@dataclass
class DiagnosticEvent:
    node: str
    level: str
    message: str
    values: dict[str, str] = field(default_factory=dict)


def received_monotonic(info: dict) -> float:
    """The monotonic-clock time [s] at which the middleware received a sample (its MessageInfo's
    ``received_timestamp`` is system time [ns]): a batched sample keeps its own arrival time."""
    age_s = (time.time_ns() - int(info.get('received_timestamp', time.time_ns()))) / 1e9
    return time.monotonic() - max(0.0, age_s)


APPLIED_T = 'applied_t'


def parameter_change(node: str, values: dict[str, str]) -> dict[str, object]:
    """One row of summary.json's ``parameter_changes``: sim time [s] of the step that applied it, node,
    name, old and new value (as the node said them on /diagnostics)."""
    return {'t': float(values[APPLIED_T]), 'node': node, 'name': values.get('parameter', ''),
            'old': values.get('old', ''), 'new': values.get('new', '')}


class Monitor(Node):
    """The launcher's node.  ``bridge_forwards(full_name)``: whether the run's Zenoh bridge forwards a
    topic (its allow/deny lists), None when the run has no bridge."""

    def __init__(self, namespace: str = '', bridge_forwards: Callable[[str], bool] | None = None) -> None:
        super().__init__(interface.LAUNCHER, namespace=namespace or None)
        self.bridge_forwards = bridge_forwards
        self.lock = threading.Lock()
        self.sim_ns: int | None = None
        self.first_clock_wall: float | None = None
        self.last_clock_wall: float | None = None
        self.rows: dict[str, list[dict[str, float]]] = {k: [] for k in SERIES_TOPICS}
        self.rejected_rows = 0
        self.status: dict[str, DiagnosticEvent] = {}
        self.events: list[DiagnosticEvent] = []
        self.finished: DiagnosticEvent | None = None
        # Every live parameter change a node applied (piperack.nodes.parameters), in arrival order.
        self.parameter_changes: list[dict[str, object]] = []
        self.create_subscription(DiagnosticArray, interface.DIAGNOSTICS, self._on_diagnostics, SERIES)
        self.series_subs = {key: self.create_subscription(Float64MultiArray, topic,
                                                          lambda m, info, k=key: self._on_series(k, m, info),
                                                          SERIES)
                            for key, topic in SERIES_TOPICS.items()}
        self.pub_start = self.create_publisher(Empty, interface.START, LATCHED)
        self._executor = LeanExecutor(batch_period_s=RECEPTION_BATCH_S)
        self._executor.add_node(self)
        self._thread = threading.Thread(target=self._spin, name='monitor', daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except Exception:  # the context is shut down under us at exit
            pass

    def stop(self) -> None:
        self._executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        self.destroy_node()

    # -- callbacks ---------------------------------------------------------------------------------
    def _on_series(self, key: str, msg: Float64MultiArray, info: dict) -> None:
        try:
            row = cv.parse_labelled(msg)
        except cv.Rejected:
            self.rejected_rows += 1
            return
        now = received_monotonic(info)
        with self.lock:
            self.rows[key].append(row)
            if key == 'truth' and 't' in row:
                self.sim_ns = cv.seconds_to_ns(row['t'])
                if self.first_clock_wall is None:
                    self.first_clock_wall = now
                self.last_clock_wall = now

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            level = cv.LEVEL_NAMES.get(st.level, str(st.level))
            values = {kv.key: kv.value for kv in st.values}
            event = DiagnosticEvent(st.name, level, st.message, values)
            with self.lock:
                previous = self.status.get(st.name)
                if previous is None or (previous.level, previous.message) != (level, st.message):
                    self.events.append(event)
                    if APPLIED_T in values:
                        self.parameter_changes.append(parameter_change(st.name, values))
                self.status[st.name] = event
                if st.name == interface.PLANT and values.get(FINISHED) == 'true':
                    self.finished = event

    # -- queries -----------------------------------------------------------------------------------
    def take_events(self) -> list[DiagnosticEvent]:
        with self.lock:
            events, self.events = self.events, []
        return events

    def status_values(self) -> dict[str, dict[str, str]]:
        """node -> the key-values of its last /diagnostics status."""
        with self.lock:
            return {name: dict(event.values) for name, event in self.status.items()}

    def snapshot_rows(self) -> dict[str, list[dict[str, float]]]:
        with self.lock:
            return {k: list(v) for k, v in self.rows.items()}

    def start_run(self) -> None:
        """Tell the plant the graph is connected (latched: it gets it whenever it matches)."""
        self.pub_start.publish(Empty())

    def missing_edges(self, running: set[str]) -> list[tuple[str, str, str]]:
        """Edges of the contract not (yet) present in the graph, as seen by this node; for the edges
        into this node, its subscription must also be matched with the publisher."""
        missing = []
        names = set(self.get_node_names())
        topics = {t: k for k, t in SERIES_TOPICS.items()}
        for topic, pub, sub in interface.expected_edges(running | {interface.LAUNCHER}):
            if pub == interface.LAUNCHER:
                continue
            if (sub == interface.LAUNCHER and topic in topics
                    and self.series_subs[topics[topic]].get_publisher_count() < 1):
                missing.append((topic, pub, sub))
                continue
            if pub not in names or sub not in names:
                missing.append((topic, pub, sub))
                continue
            resolved = self.resolve_topic_name(topic)
            pubs = {i.node_name for i in self.get_publishers_info_by_topic(resolved)}
            subs = {i.node_name for i in self.get_subscriptions_info_by_topic(resolved)}
            if pub not in pubs or sub not in subs:
                missing.append((topic, pub, sub))
        # The recorder and the bridge find topics by discovery: the run waits for their subscription on
        # every topic they take (all for the recorder, the selected ones for the bridge), so that a bag
        # or a remote monitor gets every sample from step 0 on.
        observers = [(node, selects) for node, selects in ((interface.RECORDER, lambda name: True),
                                                           (interface.BRIDGE, self.bridge_forwards))
                     if node in running and selects is not None]
        if observers:
            published = {t for t, pub, _ in interface.expected_edges(running | {interface.LAUNCHER})
                         if pub != interface.LAUNCHER}
            for topic in sorted(published | {interface.CLOCK}):
                resolved = self.resolve_topic_name(topic)
                subs = {i.node_name for i in self.get_subscriptions_info_by_topic(resolved)}
                missing += [(topic, '-', node) for node, selects in observers if selects(resolved) and node not in subs]
        return missing
