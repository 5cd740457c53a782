"""rosbag2 writer of the recorder: version-9 bags, MCAP storage, through rosbags; no rclpy here.

What rosbags' MCAP writer does on its own: messages go to an in-memory chunk, a chunk reaches the file
only when it exceeds 1 MiB, and the summary, the footer and ``metadata.yaml`` are written by
``Writer.close()`` only.  A process killed before ``close()`` therefore leaves a file that neither
rosbags nor the ``mcap`` readers open (no footer, no metadata.yaml).

Checkpoint policy (docs/BAGS.md): :meth:`BagRecorder.checkpoint` closes the pending chunk and writes
that chunk, a complete MCAP summary and footer behind the data already on disk, in one ``pwrite``,
and then ``metadata.yaml`` (atomically, by rename).  The next checkpoint writes its chunk over the
previous summary.  Between checkpoints the file on disk is a complete, readable bag of everything up
to the last checkpoint.  :meth:`BagRecorder.write` checkpoints once 0.5 s of sim time or of wall time
has passed since the last one, and the node calls :meth:`BagRecorder.poll` from a timer so an idle
stream is also flushed: a SIGKILL loses less than the last second of data.

metadata.yaml is written by rosbags with ruamel.yaml, whose representer is pure Python: about 0.1 s of
CPU per checkpoint for the ~20 topics of a run, a third of the recorder's CPU at two checkpoints per
second.  :class:`LibyamlDumper` stands in for it (the same document through PyYAML's libyaml emitter,
about 6 times cheaper); ``piperack.bench.recorder_bench`` measures a checkpoint.
"""
from __future__ import annotations

import importlib
import io
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import yaml
from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.rosbag2 import writer as rosbags_writer
from rosbags.typesys import Stores, get_typestore

BAG_VERSION = 9
# Half the 1 s loss bound: a checkpoint falls due 0.5 s after the previous one and happens at the next
# message (100 Hz streams) or the node's next poll (0.1 s timer), so a kill loses < 1 s with margin.
CHECKPOINT_PERIOD_NS = 500_000_000
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class LibyamlDumper:
    """The part of ruamel.yaml's ``YAML(typ='safe')`` that rosbags' ``Writer.close`` uses (``dump``,
    ``default_flow_style``), through PyYAML's C emitter: keys sorted and block style, as ruamel writes them."""

    def __init__(self, typ: str = 'safe') -> None:
        if typ != 'safe':
            raise ValueError(f'LibyamlDumper: only typ="safe", got {typ!r}')
        self.default_flow_style = False

    def dump(self, data, stream) -> None:
        yaml.dump(data, stream, Dumper=yaml.CSafeDumper, default_flow_style=self.default_flow_style)


rosbags_writer.YAML = LibyamlDumper  # type: ignore[attr-defined]


def message_class(msgtype: str):
    """The Python message class of ``pkg/msg/Name`` (the ROS interface packages' generated module)."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def qos_profile(history: int, depth: int, reliability: int, durability: int, *, deadline_ns: int = 0,
                lifespan_ns: int = 0, liveliness: int = 1, liveliness_lease_ns: int = 0,
                avoid_ros_namespace_conventions: bool = False) -> Qos:
    """A rosbags Qos from rmw policy values (rclpy's enums share rmw's numbering)."""
    def span(ns: int) -> QosTime:
        return QosTime(int(ns) // 1_000_000_000, int(ns) % 1_000_000_000)
    return Qos(QosHistory(history), int(depth), QosReliability(reliability), QosDurability(durability),
               span(deadline_ns), span(lifespan_ns), QosLiveliness(liveliness), span(liveliness_lease_ns),
               bool(avoid_ros_namespace_conventions))


class _Tail(io.BytesIO):
    """Bytes of the MCAP file not yet on disk; ``tell()`` reports absolute file offsets, as the MCAP
    writer's indexes need."""

    def __init__(self, base: int) -> None:
        super().__init__()
        self.base = base

    def tell(self) -> int:
        return self.base + super().tell()

    def close(self) -> None:
        """The MCAP writer closes its file after the footer; a checkpoint keeps writing afterwards."""


@dataclass
class TopicStats:
    received: int = 0
    written: int = 0


class SequenceGaps:
    """Messages missing between consecutive publication sequence numbers of a single-publisher topic.

    DDS numbers each writer's samples 1, 2, 3...; a reliable KEEP_LAST writer that overwrites samples
    its reader has not acknowledged drops them without any event at the reader, so the gaps are the
    only trace.  Topics with several publishers interleave their numbers and are not checked; a
    number that goes back (a restarted publisher) starts a new sequence.
    """

    def __init__(self) -> None:
        self._last: dict[str, int] = {}
        self.missing: dict[str, int] = {}

    def observe(self, topic: str, sequence: int | None) -> int:
        """Record ``sequence`` for ``topic``; returns how many messages were skipped before it."""
        if not sequence:
            return 0
        last = self._last.get(topic)
        self._last[topic] = sequence
        gap = sequence - last - 1 if last is not None and sequence > last else 0
        if gap:
            self.missing[topic] = self.missing.get(topic, 0) + gap
        return gap

    def forget(self, topic: str) -> None:
        """Stop checking ``topic`` (it has more than one publisher now)."""
        self._last.pop(topic, None)

    @property
    def total(self) -> int:
        return sum(self.missing.values())


class BagRecorder:
    """Writes serialized (CDR) messages into a new bag directory with crash-safe checkpoints.

    ``clock_topic`` messages set the receive time of every later message (sim time); before the first
    one the receive time is 0.  Raises rosbags' WriterError if ``path`` exists (never overwrites).
    ``record_wall_clock`` stores the wall-clock times of the first and the last /clock received in the
    bag's custom data (``wall_start_ns``, ``wall_end_ns``: the launcher's definition of the run's wall
    duration, for the real-time factor); off for samples that must be byte-for-byte reproducible.
    """

    def __init__(self, path: str | Path, *, clock_topic: str = '/clock',
                 custom_data: Mapping[str, str] | None = None,
                 checkpoint_period_ns: int = CHECKPOINT_PERIOD_NS, compress: bool = False,
                 record_wall_clock: bool = True) -> None:
        self.path = Path(path)
        self.clock_topic = clock_topic
        self.checkpoint_period_ns = checkpoint_period_ns
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        if compress:  # zstd per chunk: for committed samples; live recording stays uncompressed (cheaper)
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        storage = self._writer.storage
        storage.bio.flush()
        self._fd = storage.bio.fileno()
        self._file = storage.bio
        self._committed = storage.bio.tell()  # first byte not yet final: where the summary starts
        storage.bio = _Tail(self._committed)
        self._staged_metadata = self.path / 'metadata.next.yaml'
        self._connections: dict[str, Connection] = {}
        self.stats: dict[str, TopicStats] = {}
        self.sim_now_ns = 0
        self._record_wall_clock = record_wall_clock
        self._clock_wall_ns: tuple[int, int] | None = None  # wall time of the first and last /clock
        self._last_sim_ns = 0
        self._last_wall_ns = time.monotonic_ns()
        self.checkpoints = 0
        self.closed = False

    @property
    def topics(self) -> list[str]:
        return list(self._connections)

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = ()) -> None:
        """Register ``topic`` (``pkg/msg/Type``) with its embedded message definition (Jazzy typestore)
        and the publishers' offered QoS profiles."""
        if topic in self._connections:
            return
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=list(offered_qos))
        self.stats[topic] = TopicStats()

    def set_custom_data(self, key: str, value: str) -> None:
        """A key of the bag's custom data (metadata.yaml), stored from the next checkpoint on."""
        self._writer.set_custom_data(key, value)

    def receive_time_ns(self, topic: str, data: bytes) -> int:
        """Sim time of reception: the latest /clock (this message's own stamp when it is one)."""
        if topic == self.clock_topic:
            clock = TYPESTORE.deserialize_cdr(data, 'rosgraph_msgs/msg/Clock').clock
            self.sim_now_ns = clock.sec * 1_000_000_000 + clock.nanosec
            now = time.time_ns()
            self._clock_wall_ns = (now if self._clock_wall_ns is None else self._clock_wall_ns[0], now)
        return self.sim_now_ns

    def write(self, topic: str, data: bytes, wall_ns: int | None = None, stamp_ns: int | None = None) -> None:
        """Record one serialized message of a registered topic, stamped with the current sim time
        (or ``stamp_ns`` when copying from another bag)."""
        stats = self.stats[topic]
        stats.received += 1
        stamp = self.receive_time_ns(topic, data)
        if stamp_ns is not None:
            stamp = stamp_ns
        self._writer.write(self._connections[topic], stamp, data)
        stats.written += 1
        self.poll(wall_ns)

    def poll(self, wall_ns: int | None = None) -> bool:
        """Checkpoint when a period of sim or wall time passed since the last one; True if it did."""
        wall = time.monotonic_ns() if wall_ns is None else wall_ns
        if (self.sim_now_ns - self._last_sim_ns >= self.checkpoint_period_ns
                or wall - self._last_wall_ns >= self.checkpoint_period_ns):
            self.checkpoint(wall)
            return True
        return False

    def checkpoint(self, wall_ns: int | None = None) -> None:
        """Make everything written so far durable against a kill of this process (module docstring)."""
        writer, storage = self._writer, self._writer.storage
        if storage.chunk.bio.tell():
            storage.close_chunk()
        pending: _Tail = storage.bio
        data_end = pending.tell()
        summary = _Tail(data_end)
        storage.bio = summary
        if self._record_wall_clock and self._clock_wall_ns is not None:
            writer.set_custom_data('wall_start_ns', str(self._clock_wall_ns[0]))
            writer.set_custom_data('wall_end_ns', str(self._clock_wall_ns[1]))
        final_metadata = writer.metapath
        writer.metapath = self._staged_metadata
        writer.close()  # summary + footer into ``summary``; metadata.yaml to its staging name
        writer.metapath = final_metadata
        writer.storage = storage
        os.pwrite(self._fd, pending.getvalue() + summary.getvalue(), self._committed)
        os.replace(self._staged_metadata, final_metadata)  # only once the MCAP file agrees with it
        self._committed = data_end
        storage.bio = _Tail(data_end)
        self._last_sim_ns = self.sim_now_ns
        self._last_wall_ns = time.monotonic_ns() if wall_ns is None else wall_ns
        self.checkpoints += 1

    def close(self) -> None:
        """Final checkpoint and close: the bag is complete."""
        if self.closed:
            return
        self.checkpoint()
        self._writer.storage = None
        self._file.close()
        self.closed = True

    def __enter__(self) -> 'BagRecorder':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
