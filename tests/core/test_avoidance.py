"""Skeleton collision avoidance, eq. (16): profiles, distances, and torques through point Jacobians."""
import numpy as np
import pinocchio as pin
import pytest

from piperack.core import model as rm
from piperack.core.avoidance import (AvoidanceParams, avoidance_torques, build_skeleton, pipe_amplitude,
                                     point_jacobians_transpose, segment_points, segment_segment,
                                     self_amplitude)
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
    assert P.max_effective_mass == 1.0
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


def test_point_jacobian_transposes_match_pinocchio(robot):
    """J_p^T u from the spatial-force form equals Pinocchio's Jacobian of the application point."""
    m, data = robot
    rng = np.random.default_rng(4)
    q = rng.uniform(-1, 1, m.n)
    pin.computeJointJacobians(m.arm, data, q)
    links = rng.integers(2, m.arm.njoints, size=6)
    points, dirs = rng.normal(size=(6, 3)) * 0.3, rng.normal(size=(6, 3))
    got = point_jacobians_transpose(data, links, points, dirs)
    for row, j, p, u in zip(got, links, points, dirs):
        Jj = pin.getJointJacobian(m.arm, data, int(j), pin.LOCAL_WORLD_ALIGNED)
        Jp = Jj[:3] - pin.skew(p - data.oMi[int(j)].translation) @ Jj[3:]
        assert np.allclose(row, Jp.T @ u, atol=1e-12)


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
        B = pin.crba(m.arm, data, qq)
        B_inv = np.linalg.inv(np.triu(B) + np.triu(B, 1).T)
        return avoidance_torques(data, tip, sk, pipes, radius, B_inv, P), tip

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
    pin.computeJointJacobians(m.arm, data, q)
    B = pin.crba(m.arm, data, q)
    B = np.triu(B) + np.triu(B, 1).T
    dq = np.linalg.solve(B, res.tau)
    later, _ = evaluate(q + 1e-4 * dq / np.abs(dq).max())
    active = res.pipe_distance < P.d_start
    gain = later.pipe_distance[active] - res.pipe_distance[active]
    assert np.sum(gain) > 0.0 and later.min_pipe_distance > res.min_pipe_distance


def test_each_repulsion_accelerates_its_point_by_its_amplitude(robot):
    """One active pipe repulsion of a link with effective mass below the cap: the acceleration
    B^-1 tau_av moves its closest point along n by exactly h(d) (the scaling of eq. 16)."""
    m, data = robot
    sk = build_skeleton(m.arm, P)
    q = np.zeros(m.n)
    q[0] = q[1] = np.pi / 2                           # straight along -y, bending in the y-z plane
    pin.computeJointJacobians(m.arm, data, q)
    pin.updateFramePlacements(m.arm, data)
    tip = data.oMf[m.ee_frame].translation.copy()
    starts, ends = segment_points(data, tip, sk)
    k = 12                                            # a module in the middle of the chain
    mid = 0.5 * (starts[k] + ends[k])
    gap, thin = 0.163, 0.01                           # a thin pipe: only module k is within d_start
    pipes = np.array([mid[1:] + np.array([0.0, -(thin + sk.radius[k] + gap)]), [5.0, 5.0]])
    B = pin.crba(m.arm, data, q)
    B_inv = np.linalg.inv(np.triu(B) + np.triu(B, 1).T)
    no_self = AvoidanceParams(k1_self=0.0)
    res = avoidance_torques(data, tip, sk, pipes, np.array([thin, thin]), B_inv, no_self)
    assert res.active_pipe == 1
    u = np.array([[0.0, 0.0, 1.0]])                   # away from the pipe below
    row = point_jacobians_transpose(data, sk.seg_joint[[k]], mid[None, :], u)[0]
    assert 1.0 / (row @ B_inv @ row) < no_self.max_effective_mass
    assert float(pipe_amplitude(gap, no_self)) > 0.0
    assert row @ B_inv @ res.tau == pytest.approx(float(pipe_amplitude(gap, no_self)), rel=1e-6)
