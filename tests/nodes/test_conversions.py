"""Message <-> core conversions (piperack.nodes.conversions): pure, no ROS graph."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from piperack.core.trajectory import TrajectorySample
from piperack.nodes import conversions as cv

NAMES = ('a', 'b', 'c')


def test_stamp_round_trip():
    for ns in (0, 10_000_000, 4_210_000_000, 123_456_789_012):
        assert cv.stamp_ns(cv.stamp_msg(ns)) == ns
    assert cv.seconds_to_ns(0.01) * 421 == cv.seconds_to_ns(4.21)


def test_joint_state_reordered_by_name():
    msg = cv.joint_state_msg(5, ('c', 'a', 'b'), position=(3.0, 1.0, 2.0), velocity=(30.0, 10.0, 20.0))
    js = cv.parse_joint_state(msg, NAMES)
    assert js.stamp_ns == 5 and js.names == NAMES
    assert js.position.tolist() == [1.0, 2.0, 3.0]
    assert js.velocity.tolist() == [10.0, 20.0, 30.0]
    assert js.effort.size == 0


@pytest.mark.parametrize('names, position, velocity, reason', [
    (('a', 'b'), (1.0, 2.0), (0.0, 0.0), 'missing'),
    (('a', 'b', 'x'), (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), 'unknown'),
    (('a', 'a', 'b'), (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), 'duplicate'),
    (NAMES, (1.0, 2.0), (0.0, 0.0, 0.0), 'position: 2 values for 3 joints'),
    (NAMES, (1.0, math.nan, 3.0), (0.0, 0.0, 0.0), 'position: non-finite value at index 1'),
    (NAMES, (1.0, 2.0, 3.0), (), 'velocity: 0 values'),
    (NAMES, (1.0, 2.0, 3.0), (0.0, math.inf, 0.0), 'velocity: non-finite'),
])
def test_malformed_joint_state_rejected_with_reason(names, position, velocity, reason):
    msg = cv.joint_state_msg(0, names, position=position, velocity=velocity)
    with pytest.raises(cv.Rejected, match=reason):
        cv.parse_joint_state(msg, NAMES)


def test_command_needs_one_finite_effort_per_joint():
    ok = cv.parse_joint_state(cv.joint_state_msg(0, cv.EQUIVALENT_WHEELS, effort=(0.5, -1.5)), cv.EQUIVALENT_WHEELS,
                              require=('effort',))
    assert ok.effort.tolist() == [0.5, -1.5] and ok.position.size == 0
    with pytest.raises(cv.Rejected, match='non-finite'):
        cv.parse_joint_state(cv.joint_state_msg(0, cv.EQUIVALENT_WHEELS, effort=(math.nan, 0.0)),
                             cv.EQUIVALENT_WHEELS, require=('effort',))
    with pytest.raises(cv.Rejected, match='effort: 1 values'):
        cv.parse_joint_state(cv.joint_state_msg(0, cv.EQUIVALENT_WHEELS, effort=(0.1,)), cv.EQUIVALENT_WHEELS,
                             require=('effort',))


def test_odometry_round_trip_and_rejection():
    state = cv.RoverState(7, -1.2, 2.3, -0.3, 0.01, -0.02, 0.4)
    back = cv.parse_odometry(cv.odometry_msg(state))
    assert back.stamp_ns == 7
    assert np.allclose([back.y, back.z, back.roll, back.y_dot, back.z_dot, back.roll_dot],
                       [-1.2, 2.3, -0.3, 0.01, -0.02, 0.4])
    bad = cv.odometry_msg(state)
    bad.pose.pose.orientation.w = 2.0
    with pytest.raises(cv.Rejected, match='unit quaternion'):
        cv.parse_odometry(bad)
    bad = cv.odometry_msg(state)
    bad.child_frame_id = 'base_link'
    with pytest.raises(cv.Rejected, match='frames'):
        cv.parse_odometry(bad)
    bad = cv.odometry_msg(state)
    bad.twist.twist.angular.x = math.nan
    with pytest.raises(cv.Rejected, match='non-finite'):
        cv.parse_odometry(bad)


def test_wrench_round_trip_and_frame_check():
    w = np.array([0.1, -0.2, 3.0, 0.01, 0.02, -0.03])
    msg = cv.wrench_msg(3, cv.PROBE_FRAME, w)
    assert np.allclose(cv.parse_wrench(msg, cv.PROBE_FRAME), w)
    with pytest.raises(cv.Rejected, match='frame'):
        cv.parse_wrench(msg, cv.WORLD_FRAME)


def _samples():
    out = []
    for k in range(5):
        t = 0.5 * k
        R = pin.rpy.rpyToMatrix(0.2 * k, -0.1 * k, 0.05 * k)
        out.append(TrajectorySample(t, pin.SE3(R, np.array([0.1 * k, -1.0, 2.0 + 0.01 * k])),
                                    np.arange(6) * 0.1 * k, np.arange(6) * -0.01 * k))
    return out


def test_trajectory_round_trip_exact_at_samples_and_interpolated_between():
    samples = _samples()
    traj = cv.parse_trajectory(cv.trajectory_msg(samples, 0))
    assert traj.frame == 'world' and traj.duration == pytest.approx(2.0)
    for s in samples:
        got = traj.sample(s.t)
        assert np.allclose(got.pose.homogeneous, s.pose.homogeneous, atol=1e-9)
        assert np.allclose(got.twist, s.twist) and np.allclose(got.acceleration, s.acceleration)
    mid = traj.sample(0.75)
    assert np.allclose(mid.pose.translation, 0.5 * (samples[1].pose.translation + samples[2].pose.translation))
    half = pin.exp3(0.5 * pin.log3(samples[1].pose.rotation.T @ samples[2].pose.rotation))
    assert np.allclose(mid.pose.rotation, samples[1].pose.rotation @ half, atol=1e-9)
    after = traj.sample(5.0)  # held after the end: last pose, at rest
    assert np.allclose(after.pose.translation, samples[-1].pose.translation)
    assert not after.twist.any() and not after.acceleration.any()


def test_malformed_trajectory_rejected():
    msg = cv.trajectory_msg(_samples(), 0)
    msg.points[2].time_from_start = msg.points[1].time_from_start
    with pytest.raises(cv.Rejected, match='strictly increasing'):
        cv.parse_trajectory(msg)
    msg = cv.trajectory_msg(_samples(), 0)
    msg.joint_names = ['tool0']
    with pytest.raises(cv.Rejected, match='trajectory joints'):
        cv.parse_trajectory(msg)
    msg = cv.trajectory_msg(_samples(), 0)
    msg.points[0].velocities[0].linear.x = math.nan
    with pytest.raises(cv.Rejected, match='non-finite'):
        cv.parse_trajectory(msg)


def test_labelled_array_round_trip_and_mismatch():
    fields = {'t': 0.5, 'theta': -0.1, 'fell': 0.0}
    msg = cv.labelled_msg(fields)
    assert cv.parse_labelled(msg) == fields
    msg.data = [1.0, 2.0]
    with pytest.raises(cv.Rejected, match='3 labels but 2 values'):
        cv.parse_labelled(msg)

