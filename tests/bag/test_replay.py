"""Replay's pure parts: topic selection (always with /clock), QoS from the recorded profile, /clock bytes."""
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from piperack.bag.recorder import TYPESTORE, qos_profile
from piperack.bag.replay import clock_bytes, publisher_qos, selected


def test_selection_keeps_clock_and_matches_whole_names():
    assert selected('/mpc/status', [])
    assert selected('/clock', ['/mpc/.*'])
    assert selected('/mpc/status', ['/mpc/.*']) and not selected('/arm/status', ['/mpc/.*'])
    assert not selected('/mpc/status_extra', ['/mpc/status'])


def test_qos_follows_the_recorded_profile():
    latched = publisher_qos([qos_profile(history=1, depth=1, reliability=1, durability=1)])
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 1
    best_effort = publisher_qos([qos_profile(history=1, depth=5, reliability=2, durability=2)])
    assert best_effort.reliability == ReliabilityPolicy.BEST_EFFORT
    assert publisher_qos([]).reliability == ReliabilityPolicy.RELIABLE


def test_clock_bytes_decode_to_the_stamp():
    clock = TYPESTORE.deserialize_cdr(clock_bytes(3_250_000_000), 'rosgraph_msgs/msg/Clock').clock
    assert (clock.sec, clock.nanosec) == (3, 250_000_000)
