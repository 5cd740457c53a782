"""Node helpers without a graph: the sim-time watchdog and the parameter file lookup."""
from __future__ import annotations

from piperack.nodes.common import Freshness, params_file

PERIOD = 10_000_000


def test_freshness_is_stale_before_any_data_and_after_the_allowed_periods():
    f = Freshness(PERIOD, 5)
    assert f.stale(0)
    f.update(3 * PERIOD)
    assert not f.stale(8 * PERIOD)        # 5 periods old: still fresh
    assert f.stale(8 * PERIOD + 1)        # older than 5 periods
    f.update(2 * PERIOD)                  # an older stamp never rejuvenates
    assert f.last_ns == 3 * PERIOD
    assert f.age_periods(13 * PERIOD) == 10.0


def test_params_file_is_the_last_one_given():
    argv = ['x', '--ros-args', '--params-file', 'a.yaml', '-r', '__node:=n', '--params-file', 'b.yaml']
    assert params_file(argv) == 'b.yaml'
    assert params_file(['x']) == '<no --params-file>'
