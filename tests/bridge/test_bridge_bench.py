"""The bridge benchmark: 1 kHz JointState for 10 s through the bridge with zero loss (counted)."""
from __future__ import annotations

import math

import pytest

from piperack.bench import bridge_bench

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(110)]


def test_1khz_for_10s_without_loss():
    result = bridge_bench.run(quick=True)
    bridged, direct = result['bridged'], result['direct']
    print({k: result[k] for k in ('latency_ratio_bridged_over_direct',)}, bridged['latency_ms'],
          direct['latency_ms'])
    assert bridged['published'] == 10_000
    assert bridged['received'] == bridged['published'] and bridged['lost'] == 0 and bridged['duplicates'] == 0
    assert bridged['in_order']
    counters = bridged['bridge_counters']
    assert counters['received'] == counters['forwarded'] == 10_000 and counters['dropped'] == 0
    assert direct['lost'] == 0 and bridged['payload_bytes'] == direct['payload_bytes']
    assert all(math.isfinite(v) for v in result['latency_ratio_bridged_over_direct'].values())
