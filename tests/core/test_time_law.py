"""Quintic SE(3) time law: exact endpoints, analytic derivatives, continuity, transport."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from piperack.core.time_law import (
    MotionLimits,
    PoseTrajectory,
    SampledTrajectory,
    Segment,
    quintic,
    sample_uniformly,
    samples_from_arrays,
    samples_to_arrays,
    segment_duration,
)

H = 1e-6


def fd_twist(traj, t, h=H):
    """Central finite difference of the pose: [dp/dt; omega in W]."""
    a, b = traj.sample(t - h).pose, traj.sample(t + h).pose
    v = (b.translation - a.translation) / (2 * h)
    w = a.rotation @ pin.log3(a.rotation.T @ b.rotation) / (2 * h)
    return np.concatenate([v, w])


def random_pose(rng) -> pin.SE3:
    return pin.SE3(pin.exp3(rng.uniform(-3, 3, 3)), rng.uniform(-1, 1, 3))


def test_quintic_profile_values_and_derivatives():
    assert quintic(0.0) == (0.0, 0.0, 0.0) and quintic(1.0) == (1.0, 0.0, 0.0)
    assert quintic(0.5)[0] == pytest.approx(0.5)
    assert quintic(0.5)[1] == pytest.approx(15 / 8)
    tau_star = (3 - math.sqrt(3)) / 6
    assert quintic(tau_star)[2] == pytest.approx(10 / math.sqrt(3))
    for tau in np.linspace(0.05, 0.95, 7):
        s0, d0, dd0 = quintic(tau)
        assert (quintic(tau + H)[0] - quintic(tau - H)[0]) / (2 * H) == pytest.approx(d0, rel=1e-6)
        assert (quintic(tau + H)[1] - quintic(tau - H)[1]) / (2 * H) == pytest.approx(dd0, rel=1e-5, abs=1e-6)


def test_segment_endpoints_exact_and_derivatives_match_finite_differences():
    rng = np.random.default_rng(3)
    a, b = random_pose(rng), random_pose(rng)
    seg = Segment(1.0, 2.5, a, b)
    assert seg.sample(1.0).pose.isApprox(a, 1e-12)
    assert seg.sample(3.5).pose.isApprox(b, 1e-12)
    for t in (1.3, 2.0, 2.9):
        s = seg.sample(t)
        np.testing.assert_allclose(s.twist, fd_twist(seg, t), atol=1e-6)
        fd_acc = (seg.sample(t + H).twist - seg.sample(t - H).twist) / (2 * H)
        np.testing.assert_allclose(s.acceleration, fd_acc, atol=1e-5)
        assert s.frame == 'world'


def test_zero_rotation_segment_is_safe_and_pure_translation():
    a = pin.SE3(np.eye(3), np.zeros(3))
    b = pin.SE3(np.eye(3), np.array([0.3, -0.2, 0.1]))
    for t in np.linspace(0, 1, 11):
        s = Segment(0.0, 1.0, a, b).sample(t)
        assert np.all(np.isfinite(s.twist)) and np.all(s.twist[3:] == 0.0)
        np.testing.assert_allclose(s.pose.rotation, np.eye(3))
    hold = Segment(0.0, 1.0, b, b).sample(0.4)
    assert np.all(hold.twist == 0.0) and np.all(hold.acceleration == 0.0)


def test_near_half_turn_rotation_reaches_its_end():
    a = pin.SE3(np.eye(3), np.zeros(3))
    b = pin.SE3(pin.exp3(np.array([math.pi - 1e-7, 0.0, 0.0])), np.zeros(3))
    seg = Segment(0.0, 1.0, a, b)
    assert seg.sample(1.0).pose.isApprox(b, 1e-9)
    np.testing.assert_allclose(seg.sample(0.5).twist, fd_twist(seg, 0.5), atol=1e-6)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10 ** 6), n=st.integers(2, 5))
def test_concatenation_rests_at_knots_and_is_continuous(seed, n):
    rng = np.random.default_rng(seed)
    poses = [random_pose(rng) for _ in range(n + 1)]
    traj = PoseTrajectory.from_durations(poses, rng.uniform(0.3, 2.0, n).tolist(), t0=0.5)
    segments = [traj.segment(k) for k in range(n)]
    size = max(max(np.linalg.norm(g.displacement), np.linalg.norm(g.rotation_vector)) for g in segments)
    t_min = min(g.duration for g in segments)
    eps = 1e-5
    for t, pose in zip(traj.times, traj.poses):
        s = traj.sample(t)
        assert s.pose.isApprox(pose, 1e-9)
        assert np.abs(s.twist).max() < 1e-12 and np.abs(s.acceleration).max() < 1e-12
        # continuous across the knot: |v| <= 30 tau^2 size / T, |a| <= 60 tau size / T^2, tau = eps / T
        for e in (-eps, eps):
            near = traj.sample(t + e)
            assert np.abs(near.twist).max() <= 30 * eps ** 2 * size / t_min ** 3 + 1e-15
            assert np.abs(near.acceleration).max() <= 60 * eps * size / t_min ** 3 + 1e-15
    t = float(rng.uniform(traj.start_time + 0.01, traj.end_time - 0.01))
    np.testing.assert_allclose(traj.sample(t).twist, fd_twist(traj, t), atol=1e-5)
    assert traj.sample(traj.end_time + 3.0).pose.isApprox(poses[-1], 1e-12)
    assert traj.sample(traj.start_time - 3.0).pose.isApprox(poses[0], 1e-12)


def test_durations_from_limits_keep_peak_speed_and_acceleration():
    a = pin.SE3(np.eye(3), np.zeros(3))
    b = pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.4])), np.array([0.5, 0.0, 0.0]))
    limits = MotionLimits(max_speed=0.2, max_acceleration=0.5, max_angular_speed=1.0, max_angular_acceleration=2.0)
    T = segment_duration(a, b, limits)
    seg = Segment(0.0, T, a, b)
    samples = [seg.sample(t) for t in np.linspace(0, T, 2001)]
    v = max(np.linalg.norm(s.twist[:3]) for s in samples)
    acc = max(np.linalg.norm(s.acceleration[:3]) for s in samples)
    w = max(np.linalg.norm(s.twist[3:]) for s in samples)
    assert v <= 0.2 + 1e-9 and acc <= 0.5 + 1e-9 and w <= 1.0 + 1e-9
    assert max(v / 0.2, acc / 0.5) == pytest.approx(1.0, abs=1e-3)   # the binding limit is reached


def test_knot_times_must_increase():
    p = pin.SE3.Identity()
    with pytest.raises(ValueError, match='increase'):
        PoseTrajectory((0.0, 1.0, 1.0), (p, p, p))
    with pytest.raises(ValueError, match='durations'):
        PoseTrajectory.from_durations([p, p], [1.0, 2.0])


def test_in_frame_matches_finite_differences_in_the_rover_frame():
    rng = np.random.default_rng(5)
    traj = PoseTrajectory.from_durations([random_pose(rng) for _ in range(3)], [1.0, 1.5])
    T_sw = random_pose(rng)   # rover frame S <- W, fixed
    t = 1.7
    s = traj.sample(t).in_frame(T_sw, 'rover')
    a = traj.sample(t - H).in_frame(T_sw, 'rover').pose
    b = traj.sample(t + H).in_frame(T_sw, 'rover').pose
    np.testing.assert_allclose(s.twist[:3], (b.translation - a.translation) / (2 * H), atol=1e-6)
    np.testing.assert_allclose(s.twist[3:], a.rotation @ pin.log3(a.rotation.T @ b.rotation) / (2 * H),
                               atol=1e-6)
    assert s.frame == 'rover'


def test_dense_transport_round_trip_is_exact_on_ticks():
    rng = np.random.default_rng(11)
    traj = PoseTrajectory.from_durations([random_pose(rng) for _ in range(3)], [0.6, 0.45])
    samples = sample_uniformly(traj, 100.0)
    assert len(samples) == 106 and samples[-1].t == pytest.approx(traj.end_time)
    arrays = samples_to_arrays(samples)
    assert arrays['quaternions'].shape == (106, 4) and arrays['twists'].shape == (106, 6)
    rebuilt = SampledTrajectory(tuple(samples_from_arrays(arrays)))
    assert rebuilt.period == pytest.approx(0.01)
    for k in (0, 17, 60, 105):
        t = k * 0.01
        exact = traj.sample(t)
        for probe in (t, t + 4e-7, t - 4e-7):   # sim-time stamps rounded to the nanosecond or so
            got = rebuilt.sample(probe)
            assert got.pose.isApprox(exact.pose, 1e-12)
            np.testing.assert_allclose(got.twist, exact.twist, atol=1e-12)
            np.testing.assert_allclose(got.acceleration, exact.acceleration, atol=1e-12)
    # between ticks: the latest tick (zero-order hold), never an interpolation
    assert rebuilt.sample(0.1749).t == pytest.approx(0.17)
    assert rebuilt.sample(99.0).pose.isApprox(traj.poses[-1], 1e-12)


def test_sampled_trajectory_rejects_uneven_spacing():
    rng = np.random.default_rng(2)
    traj = PoseTrajectory.from_durations([random_pose(rng) for _ in range(2)], [1.0])
    samples = sample_uniformly(traj, 10.0)
    with pytest.raises(ValueError, match='uniformly'):
        SampledTrajectory(tuple(samples[:3] + samples[4:]))
