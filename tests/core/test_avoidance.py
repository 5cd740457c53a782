"""Skeleton collision avoidance, eq. (16): profiles, distances, and torques through point Jacobians."""
import numpy as np
import pinocchio as pin
import pytest

from piperack.core import model as rm
from piperack.core.avoidance import (
    AvoidanceParams,
    avoidance_torques,
    build_skeleton,
    clearances,
    min_clearances,
    pipe_amplitude,
    pipe_rows_below,
    point_jacobians_transpose,
    segment_points,
    segment_segment,
    self_amplitude,
    skeleton_geometry,
)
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


# --- Plain reference implementation: one segment and one pair at a time, Pinocchio's point Jacobians ---

def reference_segment_segment(p1, q1, p2, q2):
    """Closest points of two segments, scalar Ericson 5.1.9 (the straightforward form)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-12 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    return p1 + s * d1, p2 + t * d2


def reference_point_jacobian(m, data, joint, point):
    """Pinocchio's Jacobian (3, n) of a point fixed to ``joint``'s link, in S."""
    Jj = pin.getJointJacobian(m.arm, data, int(joint), pin.LOCAL_WORLD_ALIGNED)
    return Jj[:3] - pin.skew(point - data.oMi[int(joint)].translation) @ Jj[3:]


def reference_avoidance(m, data, tip, sk, pipes_yz, pipe_radius, B_inv, params):
    """Clearances, gradients and tau_av of eq. (16), evaluated row by row."""
    origins = [data.oMi[j].translation.copy() for j in range(m.arm.njoints)] + [tip]
    seg = [(origins[j], origins[j + 1]) for j in sk.seg_joint]
    n_seg, n = len(seg), m.n
    pipe_d, pipe_g = np.full((n_seg, 2), np.inf), np.zeros((n_seg, 2, n))
    tau = np.zeros(n)
    active = [0, 0]

    def repel(row, h):
        if h > 0.0:
            mass = min(1.0 / max(row @ B_inv @ row, 1e-12), params.max_effective_mass)
            return mass * h * row
        return np.zeros(n)

    for s, (a, b) in enumerate(seg):
        for k in range(2):
            if k == 1 and not sk.inspected_ok[s]:
                continue
            d = b[1:] - a[1:]
            t = min(max((pipes_yz[k] - a[1:]) @ d / (d @ d), 0.0), 1.0) if d @ d > 0.0 else 0.0
            p = a + t * (b - a)
            r = p[1:] - pipes_yz[k]
            dist = float(np.hypot(*r))
            pipe_d[s, k] = dist - pipe_radius[k] - sk.radius[s]
            u = np.array([0.0, *(r / dist)])
            pipe_g[s, k] = u @ reference_point_jacobian(m, data, sk.seg_joint[s], p)
            h = float(pipe_amplitude(pipe_d[s, k], params))
            tau += repel(pipe_g[s, k], h)
            active[0] += h > 0.0
    self_d, self_g = np.empty(len(sk.pair_a)), np.zeros((len(sk.pair_a), n))
    for i, (sa, sb) in enumerate(zip(sk.pair_a, sk.pair_b)):
        pa, pb = reference_segment_segment(*seg[sa], *seg[sb])
        dist = float(np.linalg.norm(pa - pb))
        self_d[i] = dist - sk.radius[sa] - sk.radius[sb]
        u = (pa - pb) / dist
        self_g[i] = u @ (reference_point_jacobian(m, data, sk.seg_joint[sa], pa)
                         - reference_point_jacobian(m, data, sk.seg_joint[sb], pb))
        h = float(self_amplitude(self_d[i], params))
        tau += repel(self_g[i], h)
        active[1] += h > 0.0
    return pipe_d, pipe_g, self_d, self_g, tau, active


def test_batched_avoidance_equals_the_row_by_row_reference(robot):
    """clearances(), pipe_rows_below() and avoidance_torques() (batched: one Gram matrix for all pairs, gradients of the
    active rows only) give the reference's distances, gradients and torques to rounding, with many
    pipe and self repulsions active."""
    m, data = robot
    rng = np.random.default_rng(11)
    sk = build_skeleton(m.arm, P)
    counts = np.zeros(2)
    for trial in range(12):
        q = np.r_[rng.uniform(-1.5, 1.5, 2), rng.uniform(-0.4, 0.4, m.n - 2)]
        pin.computeJointJacobians(m.arm, data, q)
        pin.updateFramePlacements(m.arm, data)
        tip = data.oMf[m.ee_frame].translation.copy()
        B = pin.crba(m.arm, data, q)
        B_inv = np.linalg.inv(np.triu(B) + np.triu(B, 1).T)
        mid = data.oMi[int(rng.integers(4, 18))].translation[1:]
        pipes = np.array([[0.0, -0.2611], mid + rng.normal(scale=0.1, size=2)])
        radius = np.array([0.1368, 0.05])
        pipe_d, pipe_g, self_d, self_g, tau, active = reference_avoidance(m, data, tip, sk, pipes, radius, B_inv, P)
        c = clearances(data, tip, sk, pipes, radius)
        assert np.array_equal(np.isinf(c.pipe_distance), np.isinf(pipe_d))
        finite = np.isfinite(pipe_d)
        assert np.allclose(c.pipe_distance[finite], pipe_d[finite], rtol=0.0, atol=1e-12)
        assert np.allclose(c.pipe_gradient, pipe_g, rtol=0.0, atol=1e-12)
        assert np.allclose(c.self_distance, self_d, rtol=0.0, atol=1e-12)
        assert np.allclose(c.self_gradient, self_g, rtol=0.0, atol=1e-12)
        near = pipe_rows_below(data, skeleton_geometry(data, tip, sk, pipes, radius), sk, 0.1)
        seg, pipe = np.nonzero(pipe_d < 0.1)
        assert np.array_equal(near.pipe, pipe) and np.allclose(near.distance, pipe_d[seg, pipe], rtol=0.0, atol=1e-12)
        assert np.allclose(near.gradient, pipe_g[seg, pipe], rtol=0.0, atol=1e-12)
        res = avoidance_torques(data, tip, sk, pipes, radius, B_inv, P)
        assert [res.active_pipe, res.active_self] == active
        assert np.allclose(res.tau, tau, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(tau).max()))
        counts += active
    assert counts[0] > 10 and counts[1] > 100             # both kinds of repulsion were exercised


def test_exempt_links_and_parallel_pairs(robot):
    """The links exempt from the inspected pipe keep +inf and a zero gradient; on the straight arm every
    pair is collinear (the parallel branch of Ericson's algorithm) and its distance is still exact."""
    m, data = robot
    sk = build_skeleton(m.arm, P)
    q = np.zeros(m.n)                                     # straight arm: pairs on one line
    pin.computeJointJacobians(m.arm, data, q)
    pin.updateFramePlacements(m.arm, data)
    tip = data.oMf[m.ee_frame].translation.copy()
    pipes = np.array([[0.0, -0.2611], tip[1:] + np.array([0.0, -0.06])])
    c = clearances(data, tip, sk, pipes, np.array([0.1368, 0.02]))
    assert np.all(np.isinf(c.pipe_distance[~sk.inspected_ok, 1]))
    assert np.all(c.pipe_gradient[~sk.inspected_ok, 1] == 0.0)
    starts, ends = segment_points(data, tip, sk)
    assert c.self_axis_dist.min() > 0.05                # no coincident axes here
    for i in range(0, len(sk.pair_a), 17):
        pa, pb = reference_segment_segment(starts[sk.pair_a[i]], ends[sk.pair_a[i]], starts[sk.pair_b[i]],
                                           ends[sk.pair_b[i]])
        assert c.self_axis_dist[i] == pytest.approx(np.linalg.norm(pa - pb), abs=1e-12)


def test_min_clearances_from_placements_equal_those_of_the_full_evaluation(robot):
    """The truth's clearances from forward kinematics alone are exactly the minima avoidance_torques
    reports after computeJointJacobians (same placements, same rows)."""
    m, data = robot
    rng = np.random.default_rng(5)
    sk = build_skeleton(m.arm, P)
    pipes, radius = np.array([[0.0, -0.2611], [0.05, -0.05]]), np.array([0.1368, 0.05])
    fk_data = m.arm.createData()
    for _ in range(8):
        q = np.r_[rng.uniform(-1.5, 1.5, 2), rng.uniform(-0.4, 0.4, m.n - 2)]
        pin.computeJointJacobians(m.arm, data, q)
        pin.updateFramePlacements(m.arm, data)
        full = avoidance_torques(data, data.oMf[m.ee_frame].translation, sk, pipes, radius, np.eye(m.n), P)
        pin.forwardKinematics(m.arm, fk_data, q)
        pin.updateFramePlacements(m.arm, fk_data)
        assert min_clearances(fk_data, fk_data.oMf[m.ee_frame].translation, sk, pipes, radius) == (
            full.min_pipe_distance, full.min_self_distance)
