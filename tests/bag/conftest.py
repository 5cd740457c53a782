"""Shared by the bag tests: Foxglove's own readers as the independent check of every bag."""
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def decode_all_mcap(mcap_file: Path) -> Counter:
    """Decode every message with Foxglove's readers (mcap + mcap_ros2), count per topic."""
    counts = Counter()
    with mcap_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            assert decoded is not None
            counts[channel.topic] += 1
    return counts


@pytest.fixture
def mcap_counts():
    return decode_all_mcap
