"""Pure route logic (piperack.bridge.routes): names, keys, filters, rates, Zenoh->ROS entries."""
from __future__ import annotations

import pytest

from piperack.bridge.routes import (
    RateLimiter,
    TopicFilter,
    max_frequency,
    parse_rate_limits,
    parse_zenoh_to_ros,
    topic_to_key,
)


def test_keys_follow_ros2_name_to_key_expr():
    assert topic_to_key('/', '/joint_states') == 'joint_states'
    assert topic_to_key('/', '/rover/odom') == 'rover/odom'
    assert topic_to_key('/robot1', '/rover/odom') == 'robot1/rover/odom'
    with pytest.raises(ValueError):
        topic_to_key('/', 'joint_states')
    with pytest.raises(ValueError):
        topic_to_key('robot1', '/joint_states')


def test_filter_is_a_full_name_match():
    f = TopicFilter.from_patterns(('/joint_states', '/rover/.*'), ('/rover/secret',))
    assert f.selects('/joint_states')
    assert not f.selects('/joint_states_raw')  # a search would accept it
    assert not f.selects('/x/joint_states')
    assert f.selects('/rover/odom')
    assert not f.selects('/rover/secret')
    alternation = TopicFilter.from_patterns(('/a|/b',), ())
    assert alternation.selects('/b') and not alternation.selects('/bc')


def test_rates_first_match_searched_like_pub_max_frequencies():
    limits = parse_rate_limits(('wrench=20', '.*=50.5'))
    assert max_frequency(limits, '/probe/wrench') == 20.0
    assert max_frequency(limits, '/joint_states') == 50.5
    assert max_frequency(parse_rate_limits(('^/odom$=5',)), '/rover/odom') is None
    for bad in ('/x', '=5', '/x=abc', '/x=0', '/x=-1', '([=5'):
        with pytest.raises(ValueError):
            parse_rate_limits((bad,))


def test_rate_limiter_admits_at_most_hz():
    limiter = RateLimiter(20.0)
    admitted = [t / 100 for t in range(100) if limiter.admit(t / 100)]  # 100 Hz for 1 s
    assert len(admitted) == 20
    assert all(b - a >= 0.05 - 1e-6 for a, b in zip(admitted, admitted[1:]))
    jittered = RateLimiter(20.0)
    times = [t / 100 + (0.004 if t % 2 else 0.0) for t in range(1000)]  # 100 Hz, 4 ms jitter, 10 s
    assert sum(jittered.admit(t) for t in times) in (200, 201)
    assert all(RateLimiter(None).admit(0.0) for _ in range(3))


def test_zenoh_to_ros_entries_need_a_type():
    assert parse_zenoh_to_ros('/cmd=std_msgs/msg/String') == ('/cmd', 'std_msgs/msg/String')
    for bad in ('/cmd', '/cmd=', 'cmd=std_msgs/msg/String', '/cmd=std_msgs/String'):
        with pytest.raises(ValueError):
            parse_zenoh_to_ros(bad)
