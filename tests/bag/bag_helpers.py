"""Helpers of the bag tests: Foxglove's own readers as the independent check of every bag, and bag copies.

A module of its own, not conftest.py: ``from conftest import ...`` gets whichever conftest another
test directory loaded first.
"""
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from piperack.bag.recorder import TYPESTORE, BagRecorder


def decode_all_mcap(mcap_file: Path) -> Counter:
    """Decode every message with Foxglove's readers (mcap + mcap_ros2), count per topic."""
    counts = Counter()
    with mcap_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            assert decoded is not None
            counts[channel.topic] += 1
    return counts


def copy_without(src: Path, out: Path, drop: str) -> Path:
    """A copy of bag ``src`` without topic ``drop`` (a bag recorded without it)."""
    from rosbags.highlevel import AnyReader
    with AnyReader([src], default_typestore=TYPESTORE) as reader, \
            BagRecorder(out, record_wall_clock=False) as rec:
        for conn, stamp, raw in reader.messages():
            if conn.topic != drop:
                rec.add_topic(conn.topic, conn.msgtype, conn.ext.offered_qos_profiles)
                rec.write(conn.topic, bytes(raw), stamp_ns=stamp)
    return out
