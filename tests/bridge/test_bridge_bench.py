"""The bridge benchmark: 1 kHz JointState for 10 s through the bridge with zero loss (counted); the fleet
row's report (the bridge's CPU per robot step)."""
from __future__ import annotations

import math

import pytest

from piperack.bench import bridge_bench

from bridge_helpers import REPO

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(110)]
SAMPLE = REPO / 'bags' / 'samples' / 'case2_excerpt'


def test_1khz_for_10s_without_loss():
    result = bridge_bench.run(quick=True, robots=0)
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


def test_fleet_row_accounts_for_every_published_sample(tmp_path):
    """Two replays of the sample bag, each with its bridge, one router, one subscriber on ``*/**``: the
    report's shape and its accounting (the numbers themselves are printed, not judged)."""
    from rosbags.highlevel import AnyReader
    fleet = bridge_bench.run_fleet(2, tmp_path, first_domain=59)
    print({r['robot']: (r['bridge_cpu_ms_per_step'], r['received_total'], r['published_total'])
           for r in fleet['per_robot']})
    with AnyReader([SAMPLE]) as reader:
        recorded = {c.topic: c.msgcount for c in reader.connections}
    assert fleet['robots'] == 2 and [r['robot'] for r in fleet['per_robot']] == ['rover1', 'rover2']
    for row in fleet['per_robot']:
        assert row['published'] == recorded                        # every message of the bag, once
        assert row['unexpected'] == {} and set(row['received']) == set(recorded)
        assert row['published_total'] == sum(recorded.values())
        assert row['received_total'] == sum(row['received'].values())
        assert row['received_total'] + row['lost'] == row['published_total']
        assert 0 < row['steps'] <= recorded[bridge_bench.STEP_TOPIC]
        assert row['bridge_cpu_s'] > 0 and math.isfinite(row['bridge_cpu_ms_per_step'])
        assert row['bridge_dropped'] is not None
    assert fleet['published_total'] == 2 * sum(recorded.values())
    assert fleet['received_total'] == sum(r['received_total'] for r in fleet['per_robot'])
