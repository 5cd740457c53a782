"""Skeleton collision avoidance, eq. (16): profiles, distances, and torques through point Jacobians."""
import numpy as np
import pinocchio as pin
import pytest

from piperack.core import model as rm
from piperack.core.avoidance import (AvoidanceParams, avoidance_torques, build_skeleton,
                                     joint_torques_from_link_wrenches, pipe_amplitude, segment_points,
                                     segment_segment, self_amplitude)
from piperack.core.config import ConfigError, build

P = AvoidanceParams()


def test_profiles_are_continuous_repulsive_and_zero_beyond_d_start():
    d = np.linspace(0.0, 0.3, 3001)
    for h in (pipe_amplitude(d, P), self_amplitude(d, P)):
        assert np.all(h >= 0.0)
        assert np.all(h[d >= P.d_start] == 0.0)
        assert np.all(np.diff(h) <= 1e-15)                   # non-increasing with distance
        assert np.max(np.abs(np.diff(h))) < 0.01            # no jump anywhere (step 0.1 mm)
    eps = 1e-9
    assert self_amplitude(P.d_start - eps, P) == pytest.approx(0.0, abs=1e-6)
    assert self_amplitude(P.d_start - eps, P) > 0.0         # never attractive at activation
    assert pipe_amplitude(P.d0, P) == pytest.approx(0.8 * np.expm1(0.8))
    assert self_amplitude(P.d0, P) > 0.5 * P.k1_self


def test_params_are_validated():
    with pytest.raises(ConfigError):
        build(AvoidanceParams, {'d0': 0.2, 'd_start': 0.1})
    with pytest.raises(ConfigError):
        build(AvoidanceParams, {'self_min_separation': 1})


def test_segment_distance_matches_brute_force():
    rng = np.random.default_rng(0)
    p1, q1, p2, q2 = (rng.normal(size=(200, 3)) for _ in range(4))
    q2[:20] = p2[:20] + 2.0 * (q1[:20] - p1[:20])           # parallel pairs
    a, b = segment_segment(p1, q1, p2, q2)
    got = np.linalg.norm(a - b, axis=1)
    s = np.linspace(0, 1, 201)
    for i in range(0, 200, 7):
        A = p1[i] + s[:, None] * (q1[i] - p1[i])
        Bs = p2[i] + s[:, None] * (q2[i] - p2[i])
        brute = np.min(np.linalg.norm(A[:, None] - Bs[None], axis=2))
        assert got[i] <= brute + 1e-12 and got[i] == pytest.approx(brute, abs=2e-2 * np.linalg.norm(q1[i] - p1[i]))


@pytest.fixture(scope='module')
def robot():
    m = rm.load_robot_model()
    return m, m.arm.createData()


def test_torques_equal_point_jacobian_transpose(robot):
    """tau = sum J_p^T f with Pinocchio's Jacobian of each force's application point."""
    m, data = robot
    rng = np.random.default_rng(4)
    q = rng.uniform(-1, 1, m.n)
    pin.computeJointJacobians(m.arm, data, q)
    wrench = np.zeros((m.arm.njoints, 6))
    want = np.zeros(m.n)
    for _ in range(6):
        j = int(rng.integers(2, m.arm.njoints))
        p, f = rng.normal(size=3) * 0.3, rng.normal(size=3)
        wrench[j] += np.concatenate([f, np.cross(p, f)])
        Jj = pin.getJointJacobian(m.arm, data, j, pin.LOCAL_WORLD_ALIGNED)
        r = p - data.oMi[j].translation
        Jp = Jj[:3] - pin.skew(r) @ Jj[3:]
        want += Jp.T @ f
    assert np.allclose(joint_torques_from_link_wrenches(data, wrench), want, atol=1e-12)


def test_distances_and_repulsion_direction(robot):
    """Clearances match a sampled skeleton; the acceleration B^-1 tau moves links away (d grows)."""
    m, data = robot
    sk = build_skeleton(m.arm, P)
    q = np.zeros(m.n)
    q[1] = np.pi / 2
    q[2:20] = -0.15                                          # curl the chain down in the y-z plane
    radius = np.array([0.1368, 0.1368])
    pin.forwardKinematics(m.arm, data, q)
    mid = data.oMi[10].translation[1:]
    pipes = np.array([[0.0, -0.2611], mid + np.array([0.0, -(0.1368 + P.link_radius + 0.06)])])

    def evaluate(qq):
        pin.computeJointJacobians(m.arm, data, qq)
        pin.updateFramePlacements(m.arm, data)
        tip = data.oMf[m.ee_frame].translation.copy()
        return avoidance_torques(data, tip, sk, pipes, radius, P), tip

    res, tip = evaluate(q)
    starts, ends = segment_points(data, tip, sk)
    s = np.linspace(0, 1, 401)[:, None]
    for k in range(2):
        brute = [np.min(np.linalg.norm((a + s * (b - a))[:, 1:] - pipes[k], axis=1)) for a, b in zip(starts, ends)]
        expect = np.array(brute) - radius[k] - sk.radius
        if k == 1:
            expect[~sk.inspected_ok] = np.inf
        assert np.allclose(res.pipe_distance[:, k], expect, atol=1e-5)
    assert np.all(np.isinf(res.pipe_distance[-P.contact_end_links:, 1]))
    assert res.active_pipe > 0 and res.active_self > 0
    B = pin.crba(m.arm, data, q)
    B = np.triu(B) + np.triu(B, 1).T
    dq = np.linalg.solve(B, res.tau)
    later, _ = evaluate(q + 1e-4 * dq / np.abs(dq).max())
    active = res.pipe_distance < P.d_start
    gain = later.pipe_distance[active] - res.pipe_distance[active]
    assert np.sum(gain) > 0.0 and later.min_pipe_distance > res.min_pipe_distance
