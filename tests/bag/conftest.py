"""Shared by the bag tests: Foxglove's own readers as the independent check of every bag (bag_helpers)."""
import pytest
from bag_helpers import decode_all_mcap


@pytest.fixture
def mcap_counts():
    return decode_all_mcap
