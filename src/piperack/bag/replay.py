"""Replay of a recorded bag onto ROS topics: the raw CDR bytes, paced by the bag's sim-time stamps.

Publishers take the QoS each topic was recorded with (the first offered profile: latched topics stay
transient-local), and publish serialized bytes (``Publisher.publish(bytes)``, no deserialisation).  The
bag's /clock is replayed with everything else; a bag without /clock gets one synthesised from the
message stamps (at most one per 10 ms of sim time), so sim-time nodes can run from a recording.

Under a namespace (``namespace=``, ``piperack replay --namespace NS``) every recorded topic is published
re-rooted: the recorded namespace is replaced by NS (``'/'`` or ``''``: the root).  The recorded
namespace is read from the topic names, as ``piperack analyze`` does (``bag.analyze.bag_namespace``:
the prefix of the bag's ``/plant/truth``; the recorder's metadata does not hold it): a bag of
``piperack run --namespace /rover1`` has ``/rover1/plant/truth``, so its ``/rover1/mpc/status`` is
replayed under ``/rover2`` as ``/rover2/mpc/status`` and its ``/rover1/clock`` as ``/rover2/clock``.  A
topic outside the recorded namespace (and every topic of a bag without ``/plant/truth``) keeps its whole
name under NS (``/tf`` -> ``/rover2/tf``).  The clock, recorded or synthesised, is ``NS/clock``, where
the nodes of ``piperack run --namespace NS`` read it (without NS: the recorded namespace's clock).
Topic selection (``topics=``, ``--topics``) matches the recorded names.
"""
from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import QosDurability, QosReliability

from piperack import interface
from piperack.bag.analyze import bag_namespace, open_bag
from piperack.bag.recorder import TYPESTORE, message_class

CLOCK = '/clock'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
SYNTHETIC_CLOCK_PERIOD_NS = 10_000_000


def publisher_qos(offered) -> QoSProfile:
    """The recorded profile as an rclpy QoS (reliable/volatile, depth 10 when none was recorded)."""
    if not offered:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10)
    q = offered[0]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(1, q.depth),
                      reliability=ReliabilityPolicy.BEST_EFFORT if q.reliability == QosReliability.BEST_EFFORT
                      else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if q.durability == QosDurability.TRANSIENT_LOCAL
                      else DurabilityPolicy.VOLATILE)


def selected(topic: str, patterns: Sequence[str], clock: str = CLOCK) -> bool:
    """Whether recorded ``topic`` is replayed: it matches one of ``patterns`` (all when none), or it is
    the bag's ``clock``."""
    return not patterns or topic == clock or any(re.fullmatch(p, topic) for p in patterns)


def rerooted(topic: str, recorded_namespace: str, namespace: str | None) -> str:
    """The name recorded ``topic`` is published under: unchanged when ``namespace`` is None, else with
    ``recorded_namespace`` (``''`` for the root) replaced by ``namespace`` (``''``/``'/'``: the root; a
    topic outside the recorded namespace keeps its whole name under ``namespace``)."""
    if namespace is None:
        return topic
    name = interface.relative(topic, recorded_namespace) if recorded_namespace else None
    return interface.resolve(name if name is not None else topic[1:], namespace)


def published_names(topics: Sequence[str], recorded_namespace: str, namespace: str | None) -> dict[str, str]:
    """Recorded topic -> published name (:func:`rerooted`); ValueError for a malformed ``namespace``
    (naming it) or for two recorded topics that would share one name."""
    if namespace is not None:
        namespace = interface.check_namespace(namespace)
    names: dict[str, str] = {}
    for topic in topics:
        name = rerooted(topic, recorded_namespace, namespace)
        clash = next((t for t, n in names.items() if n == name), None)
        if clash is not None:
            raise ValueError(f'recorded topics {clash} and {topic} would both be replayed as {name}')
        names[topic] = name
    return names


def clock_bytes(stamp_ns: int) -> bytes:
    clock = TYPESTORE.types[CLOCK_TYPE](clock=TYPESTORE.types['builtin_interfaces/msg/Time'](
        sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000))
    return bytes(TYPESTORE.serialize_cdr(clock, CLOCK_TYPE))


def wait_for_subscribers(pubs: Mapping[str, Any], count: int, timeout_s: float) -> None:
    """Until every publisher of ``pubs`` (topic -> rclpy publisher) has ``count`` matched subscriptions;
    TimeoutError naming the topics still short of them after ``timeout_s`` of wall time."""
    deadline = time.monotonic() + timeout_s
    while True:
        short = sorted(t for t, p in pubs.items() if p.get_subscription_count() < count)
        if not short:
            return
        if time.monotonic() > deadline:
            raise TimeoutError(f'fewer than {count} subscriber(s) after {timeout_s:g} s on {", ".join(short)}')
        time.sleep(0.01)


def replay(node: Node, bag_dir: str | Path, *, rate: float = 1.0, topics: Sequence[str] = (),
           wait_s: float = 0.0, subscribers: int = 0, subscriber_timeout_s: float = 30.0,
           namespace: str | None = None) -> dict[str, int]:
    """Publish the bag's messages (recorded topics matching any regex of ``topics``; all by default) at
    ``rate`` times the recorded speed (0: as fast as possible), re-rooted under ``namespace`` when given
    (module docstring).  Before the first message: until every topic has ``subscribers`` matched
    subscriptions (a recorder that must get everything: discovery takes as long as it takes on a loaded
    machine), then ``wait_s`` more.  Returns messages sent per published topic name."""
    sent: dict[str, int] = {}
    with open_bag(bag_dir) as reader:
        recorded_ns = bag_namespace([c.topic for c in reader.connections])
        recorded_clock = recorded_ns + CLOCK
        names = published_names(sorted({c.topic for c in reader.connections} | {recorded_clock}), recorded_ns,
                                namespace)
        clock = names[recorded_clock]
        conns = [c for c in reader.connections if selected(c.topic, topics, recorded_clock)]
        pubs = {names[c.topic]: node.create_publisher(message_class(c.msgtype), names[c.topic],
                                                      publisher_qos(c.ext.offered_qos_profiles)) for c in conns}
        has_clock = clock in pubs
        if not has_clock:
            pubs[clock] = node.create_publisher(message_class(CLOCK_TYPE), clock, publisher_qos(()))
        wait_for_subscribers(pubs, subscribers, subscriber_timeout_s)
        time.sleep(wait_s)
        start_wall, first, last_clock = time.monotonic(), None, None
        for conn, stamp, raw in reader.messages(connections=conns):
            first = stamp if first is None else first
            if rate > 0:
                delay = start_wall + (stamp - first) * 1e-9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            if not has_clock and (last_clock is None or stamp - last_clock >= SYNTHETIC_CLOCK_PERIOD_NS):
                pubs[clock].publish(clock_bytes(stamp))
                sent[clock] = sent.get(clock, 0) + 1
                last_clock = stamp
            name = names[conn.topic]
            pubs[name].publish(bytes(raw))
            sent[name] = sent.get(name, 0) + 1
    return sent
