"""Collision avoidance of Section 7.2, eq. (16): the skeleton algorithm (De Santis et al. [36]).

Skeleton.  Each arm link k = 2..n is a capsule around the segment from the origin of joint k to the
origin of joint k+1 (the probe link n: from joint n to the probe tip), of the half-width of its
collision body: ``tilt_radius`` for link 2 (the 0.03 m tilt box), ``link_radius`` for the modules (the
0.055 m cubes), ``probe_radius`` for the probe; link 1 (the turret) has zero length (joints 1 and 2
intersect) and is covered by link 2.  All points in S.

Distances (clearances, [m]):
- link-pipe: the pipes are cylinders along world x, which is also x of S (the rover rolls about x), so
  the clearance is the 2-D distance in the y-z plane of S from the segment to the pipe axis, minus the
  pipe radius R_p and the link radius;
- link-link: the distance between the two segments minus both radii, for links at least
  ``self_min_separation`` apart along the chain (closer ones overlap by construction: the 0.055 m module
  cubes are longer than the 0.0525 m module pitch).
The two links at the probe end are exempt from the inspected pipe: the task brings them into contact.

Repulsive force (16): f_i = m_i h(d) n_i, n_i = (p_a - p_b) / ||p_a - p_b||, at the closest point p_a of
the link axis (and -f_i at p_b for a link-link pair).  h is an acceleration amplitude [m/s^2] and
m_i = min(Lambda_i, m_max), Lambda_i = 1 / (n_i^T J_i B^-1 J_i^T n_i) the effective mass of the point
(for a pair: of the two points' relative motion) along n_i [kg].  Why: as raw forces the paper's
amplitudes (about 1 N) fling this arm's 0.02 kg distal modules at hundreds of rad/s^2 while barely moving
the heavy base links, whose collisions are the ones that happen; scaled by the effective mass, each
repulsion gives its point about h along n_i whatever the inertia behind it, and the cap m_max keeps a
nearly immobile pair (Lambda_i -> inf) from dominating.  The amplitude is
- pipes, exponential:  h(d) = k1 (exp(k2 xi) - 1),  xi = (d_start - d) / (d_start - d0),
- self, sigmoid:       h(d) = k1 (s(d) - s(d_start)) / (1 - s(d_start)),  s(d) = 1 / (1 + exp(k2 (d - d_m))),
                       d_m = (d0 + d_start) / 2,
both zero for d >= d_start, continuous there (the sigmoid is shifted so that it is exactly zero at its
activation distance, never attractive) and increasing as d decreases.  d in m, k1 in m/s^2, k2 in 1
(pipes, xi is dimensionless) or 1/m (sigmoid).

Generalised force: tau_av = sum_i J_i(p_i)^T f_i, J_i the point Jacobian of the link carrying p_i,
from the joint Jacobians in S (``pin.computeJointJacobians``): a force f at p is the spatial force
(f, p x f) at S's origin, and joint j of the serial chain transmits it iff j moves the link, so
J_p^T f = [S_j . (f, p x f)]_{j <= link} (tested against Pinocchio's point Jacobians).  The
acceleration u_av = B^-1 tau_av enters eq. (17) at the third priority.

Evaluation (the controller's hot path; tests/core/test_avoidance.py keeps a row-by-row reference): all
rows at once, without per-pair Python: the dot products of every pair's closest-point problem are
entries of one Gram matrix of the segments' starts and directions, the closest points and distances are
computed for all rows in a few array operations, and the point Jacobians only for the active rows, in
one product with the joint Jacobians.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from piperack.core.geometry import cross


@dataclass(frozen=True)
class AvoidanceParams:
    """Eq. (16) gains and distances (paper Sec. 8.2 values)."""

    k1_pipe: float = 0.8
    k2_pipe: float = 0.8
    k1_self: float = 1.5
    k2_self: float = 35.0
    d_start: float = 0.164
    d0: float = 0.03
    link_radius: float = 0.0275
    tilt_radius: float = 0.015
    probe_radius: float = 0.008
    self_min_separation: int = 3
    contact_end_links: int = 2
    max_effective_mass: float = 1.0   # m_max [kg]

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if not 0.0 < self.d0 < self.d_start:
            raise ValueError(f'need 0 < d0 < d_start, got d0={self.d0}, d_start={self.d_start}')
        for name in ('k1_pipe', 'k2_pipe', 'k1_self', 'k2_self', 'link_radius', 'tilt_radius', 'probe_radius',
                     'max_effective_mass'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name}: must be >= 0, got {getattr(self, name)}')
        if self.self_min_separation < 2:
            raise ValueError(f'self_min_separation: must be >= 2 (adjacent links share a joint), '
                             f'got {self.self_min_separation}')


def pipe_amplitude(d: np.ndarray, p: AvoidanceParams) -> np.ndarray:
    """Exponential profile h(d) for the pipes [m/s^2]."""
    d = np.asarray(d, dtype=float)
    return np.where(d < p.d_start, _pipe_profile(np.minimum(d, p.d_start), p), 0.0)


def self_amplitude(d: np.ndarray, p: AvoidanceParams) -> np.ndarray:
    """Sigmoid profile h(d) for link-link pairs [m/s^2], exactly zero at and beyond d_start."""
    d = np.asarray(d, dtype=float)
    return np.where(d < p.d_start, _self_profile(d, p), 0.0)


def _pipe_profile(d: np.ndarray, p: AvoidanceParams) -> np.ndarray:
    """k1 (exp(k2 xi) - 1), xi = (d_start - d) / (d_start - d0): h(d) for d < d_start."""
    return p.k1_pipe * np.expm1(p.k2_pipe * ((p.d_start - d) / (p.d_start - p.d0)))


def _self_profile(d: np.ndarray, p: AvoidanceParams) -> np.ndarray:
    """k1 (s(d) - s(d_start)) / (1 - s(d_start)): h(d) for d < d_start."""
    dm = 0.5 * (p.d0 + p.d_start)
    s_start = 1.0 / (1.0 + np.exp(p.k2_self * (p.d_start - dm)))
    s = 1.0 / (1.0 + np.exp(np.minimum(np.maximum(p.k2_self * (d - dm), -60.0), 60.0)))
    return p.k1_self * (s - s_start) / (1.0 - s_start)


@dataclass(frozen=True)
class Skeleton:
    """Which links carry capsules and which pairs are checked (fixed for a model).

    With the index tables of the batched evaluation (built once by :func:`build_skeleton`).

    Rows of the batched evaluation: 2 s + k the clearance of segment s to pipe k (k = 0 support,
    1 inspected), then 2 m + i the clearance of pair i.
    """

    seg_joint: np.ndarray    # (m,) Pinocchio joint id of the link carrying segment s (its start joint)
    radius: np.ndarray       # (m,) capsule radius of segment s [m]
    pair_a: np.ndarray       # (p,) self pairs: segment indices a < b
    pair_b: np.ndarray
    inspected_ok: np.ndarray  # (m,) bool: segment checked against the inspected pipe
    seg_end: np.ndarray      # (m,) row of segment s's end point in [joint origins; tip]
    gram_index: np.ndarray   # (7, p) flat indices into the Gram matrix of [starts; directions] (see _pairs)
    pair_rows: np.ndarray    # (4, p) rows of s_a, d_a, s_b, d_b in [starts; directions]
    row_mask: np.ndarray     # (2 m + p, n) joint columns a row's gradient has, with its sign (see _gradients)
    pair_radius: np.ndarray  # (2, p) radius of segment a, of segment b [m]
    exempt_rows: np.ndarray  # the rows of the links exempt from the inspected pipe


def build_skeleton(arm: pin.Model, params: AvoidanceParams) -> Skeleton:
    """Skeleton of a serial arm model (joint k's parent is k-1); the last segment ends at the tip."""
    n = arm.njoints - 1
    if any(arm.parents[j] != j - 1 for j in range(1, arm.njoints)):
        raise ValueError('the skeleton algorithm here assumes a serial chain')
    links = np.arange(2, n + 1)
    m = len(links)
    a, b = np.triu_indices(m, k=params.self_min_separation)
    inspected_ok = links <= n - params.contact_end_links
    radius = np.full(m, params.link_radius)
    radius[0], radius[-1] = params.tilt_radius, params.probe_radius
    # Per pair: d_a.d_a, d_b.d_b, d_a.d_b, d_a.s_a, d_a.s_b, d_b.s_a, d_b.s_b (Ericson's dot products),
    # as entries of the Gram matrix of [starts (rows 0..m-1); directions (rows m..2m-1)].
    da, db = a + m, b + m
    gram_index = np.array([da, db, da, da, da, db, db]) * (2 * m) + np.array([da, db, db, a, b, a, b])
    # Joint j + 1 moves segment s iff j + 1 <= seg_joint[s].  Pipe rows: those columns (none for the
    # links exempt from the inspected pipe); pair rows: minus the columns that move b but not a.
    moves = (np.arange(1, n + 1)[None, :] <= links[:, None]).astype(float)
    pipe_mask = np.repeat(moves, 2, axis=0)
    exempt_rows = 2 * np.flatnonzero(~inspected_ok) + 1
    pipe_mask[exempt_rows] = 0.0
    return Skeleton(links, radius, a, b, inspected_ok, np.append(links[1:], n + 1), gram_index,
                    np.array([a, da, b, db]), np.vstack([pipe_mask, moves[a] - moves[b]]),
                    np.array([radius[a], radius[b]]), exempt_rows)


@dataclass(frozen=True)
class AvoidanceResult:
    """Eq. (16) evaluated at one configuration."""

    tau: np.ndarray               # (n,) sum_i J_i^T f_i [N m]
    pipe_distance: np.ndarray     # (m, 2) clearance of each segment to [support, inspected] pipe [m]
    self_distance: np.ndarray     # (p,) clearance of each checked link pair [m]
    active_pipe: int              # number of active link-pipe repulsions
    active_self: int              # number of active link-link repulsions
    geometry: SkeletonGeometry    # every row's closest points (for pipe_rows_below, without recomputing them)

    @property
    def min_pipe_distance(self) -> float:
        """The smallest link-pipe clearance [m]."""
        return float(self.pipe_distance.min())

    @property
    def min_self_distance(self) -> float:
        """The smallest link-link clearance [m] (inf without checked pairs)."""
        return float(self.self_distance.min()) if self.self_distance.size else float('inf')


def _skeleton_points(data: pin.Data, tip: np.ndarray) -> np.ndarray:
    """[joint origins; tip] (njoints + 1, 3) in S (after forward kinematics)."""
    return np.array([*(M.translation for M in data.oMi.tolist()), tip])


def segment_points(data: pin.Data, tip: np.ndarray, sk: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """Segment end points (m, 3) in S from the joint placements (after forward kinematics)."""
    points = _skeleton_points(data, tip)
    return points.take(sk.seg_joint, 0), points.take(sk.seg_end, 0)


def _clamp01(x: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(x, 0.0), 1.0)


def _closest_parameters(a: np.ndarray, e: np.ndarray, b: np.ndarray, c: np.ndarray, f: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Ericson's (5.1.9) clamped parameters (s, t) of the closest points of two segments.

    The points are p1 + s d1, p2 + t d2, from a = d1.d1, e = d2.d2, b = d1.d2, c = d1.r, f = d2.r, r = p1
    - p2 (rows).

    s of the lines (0 for parallel segments), clamped; t for that s, and where t had to be clamped,
    s again for the clamped t ((b t - c) / a, i.e. -c / a at t = 0 and (b - c) / a at t = 1).
    """
    tiny = 1e-12
    ae = a * e
    denom = ae - b * b
    s = np.zeros_like(a)
    np.divide(b * f - c * e, denom, out=s, where=denom > tiny * ae)   # denom > 0 there
    s = _clamp01(s)
    t = (b * s + f) / np.where(e > tiny, e, 1.0)
    t_clamped = _clamp01(t)
    s_again = _clamp01((b * t_clamped - c) / np.where(a > tiny, a, 1.0))
    return np.where(t_clamped != t, s_again, s), t_clamped


def segment_segment(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Closest points between segments [p1, q1] and [p2, q2], vectorised over rows (Ericson, 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    s, t = _closest_parameters(np.einsum('ij,ij->i', d1, d1), np.einsum('ij,ij->i', d2, d2),
                               np.einsum('ij,ij->i', d1, d2), np.einsum('ij,ij->i', d1, r),
                               np.einsum('ij,ij->i', d2, r))
    return p1 + s[:, None] * d1, p2 + t[:, None] * d2


def _pipes(starts: np.ndarray, dirs: np.ndarray, pipes_yz: np.ndarray, points: np.ndarray, offsets: np.ndarray
           ) -> None:
    """Closest point of every segment to each pipe axis.

    The axes are the lines along x through (y, z) = pipes_yz[k]; the points go into ``points`` (m, 2, 3),
    and its y-z offset from the axis into ``offsets`` (m, 2, 2).
    """
    d = dirs[:, 1:]
    dd = np.einsum('ij,ij->i', d, d)
    t = np.einsum('ikj,ij->ik', pipes_yz[None] - starts[:, None, 1:], d) / np.where(dd > 0.0, dd, 1.0)[:, None]
    np.add(starts[:, None, :], _clamp01(t)[..., None] * dirs[:, None, :], out=points)
    np.subtract(points[..., 1:], pipes_yz, out=offsets)


def _pairs(X: np.ndarray, sk: Skeleton, p_b: np.ndarray, diff: np.ndarray) -> None:
    """Closest points of the checked segment pairs, from X = [starts; directions] (2 m, 3).

    p_b goes into ``p_b`` (p, 3), p_a - p_b into ``diff``.  Every dot product of Ericson's algorithm is
    an entry of the one Gram matrix X X^T (c = d_a.s_a - d_a.s_b, f = d_b.s_a - d_b.s_b).
    """
    a, e, b, c_a, c_b, f_a, f_b = (X @ X.T).take(sk.gram_index)
    s, t = _closest_parameters(a, e, b, c_a - c_b, f_a - f_b)
    s_a, d_a, s_b, d_b = X.take(sk.pair_rows, 0)
    np.add(s_b, t[:, None] * d_b, out=p_b)
    np.subtract(s_a + s[:, None] * d_a, p_b, out=diff)


@dataclass(frozen=True)
class SkeletonGeometry:
    """Every row of the skeleton (see :class:`Skeleton`) at one configuration.

    First the 2 m link-pipe rows (segment s against the [support, inspected] pipe at rows 2 s, 2 s + 1),
    then the p checked link pairs.
    """

    clearance: np.ndarray   # (2 m + p,) [m]; +inf for the rows not checked
    distance: np.ndarray    # (2 m + p,) closest point to the pipe axis, or between the pair's axes [m]
    points: np.ndarray      # (2 m + p, 3) where the row's force acts: the closest point (p_b of a pair) [m]
    offsets: np.ndarray     # (2 m + p, 3) from the obstacle to that point: (0, y-z offset) or p_a - p_b [m]


def skeleton_geometry(data: pin.Data, tip: np.ndarray, sk: Skeleton, pipes_yz: np.ndarray, pipe_radius: np.ndarray
                      ) -> SkeletonGeometry:
    """The closest points of every row, written into one set of arrays (no per-pair objects)."""
    joints = _skeleton_points(data, tip)
    m, k = len(sk.seg_joint), sk.gram_index.shape[1]
    X = np.empty((2 * m, 3))                     # [starts; directions]
    starts, dirs = X[:m], X[m:]
    joints.take(sk.seg_joint, 0, out=starts)
    np.subtract(joints.take(sk.seg_end, 0), starts, out=dirs)
    points, offsets = np.empty((2 * m + k, 3)), np.empty((2 * m + k, 3))
    offsets[:2 * m, 0] = 0.0
    _pipes(starts, dirs, pipes_yz, points[:2 * m].reshape(m, 2, 3), offsets[:2 * m, 1:].reshape(m, 2, 2))
    _pairs(X, sk, points[2 * m:], offsets[2 * m:])
    distance = np.sqrt(np.einsum('ij,ij->i', offsets, offsets))
    clearance = np.empty(2 * m + k)
    pipe = clearance[:2 * m].reshape(m, 2)
    np.subtract(distance[:2 * m].reshape(m, 2), pipe_radius, out=pipe)
    pipe -= sk.radius[:, None]
    np.subtract(distance[2 * m:], sk.pair_radius[0], out=clearance[2 * m:])
    clearance[2 * m:] -= sk.pair_radius[1]
    clearance[sk.exempt_rows] = np.inf
    return SkeletonGeometry(clearance, distance, points, offsets)


def _gradients(data: pin.Data, points: np.ndarray, normals: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Rows u^T J(p) (k, n) for unit normals u at points p, with their ``Skeleton.row_mask`` rows.

    A pipe row is J_p^T u of its closest point (see :func:`point_jacobians_transpose`); a pair row u^T
    (J(p_a) - J(p_b)) is minus the columns of J(p_b)^T u of the joints that do not move p_a: the joints
    that move both links move them rigidly, i.e. p_a - p_b, which is parallel to u, only rotates and the
    distance does not change.
    """
    w = np.empty((len(points), 6))
    w[:, :3] = normals
    w[:, 3:] = cross(points, normals)
    return (w @ data.J) * mask


def _row_gradients(data: pin.Data, g: SkeletonGeometry, sk: Skeleton, rows: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The unit normals (k, 3) and gradient rows (k, n) of the skeleton's ``rows`` in ``g``."""
    normals = g.offsets.take(rows, 0) / np.maximum(g.distance.take(rows), 1e-9)[:, None]
    return normals, _gradients(data, g.points.take(rows, 0), normals, sk.row_mask.take(rows, 0))


@dataclass(frozen=True)
class Clearances:
    """Every checked clearance at one configuration, with its gradient d d_i / dq (n,) per row.

    Pipe rows: u_i^T J(p_i), p_i the segment's closest point to the pipe axis, u_i the unit normal from
    the axis in the y-z plane; self rows: u_i^T (J(p_a) - J(p_b)), u_i = (p_a - p_b) / |p_a - p_b|.  A
    distance changes by grad_i . dq dt to first order (the closest points move along the segments only
    to second order).  Unchecked pipe rows (the last links against the inspected pipe) are +inf with a
    zero gradient; coincident self axes get a zero gradient (no direction).
    """

    pipe_distance: np.ndarray     # (m, 2) segment s to [support, inspected] pipe surface [m]
    pipe_gradient: np.ndarray     # (m, 2, n) [m/rad]
    self_distance: np.ndarray     # (p,) checked pair [m]
    self_gradient: np.ndarray     # (p, n)
    pipe_normal_dist: np.ndarray  # (m, 2) distance of the closest point to the pipe axis [m]
    self_axis_dist: np.ndarray    # (p,) distance between the pair's axes [m]


def clearances(data: pin.Data, tip: np.ndarray, sk: Skeleton, pipes_yz: np.ndarray, pipe_radius: np.ndarray
               ) -> Clearances:
    """Link-pipe and link-link clearances of the capsule skeleton and their gradients.

    From the placements and joint Jacobians in ``data`` (after ``pin.computeJointJacobians``).
    """
    g = skeleton_geometry(data, tip, sk, pipes_yz, pipe_radius)
    m2 = 2 * len(sk.seg_joint)
    normals = g.offsets / np.maximum(g.distance, 1e-9)[:, None]
    normals[m2:][g.distance[m2:] <= 1e-9] = 0.0              # coincident axes: no direction
    rows = _gradients(data, g.points, normals, sk.row_mask)
    return Clearances(g.clearance[:m2].reshape(-1, 2), rows[:m2].reshape(m2 // 2, 2, -1), g.clearance[m2:],
                      rows[m2:], g.distance[:m2].reshape(-1, 2), g.distance[m2:])


@dataclass(frozen=True)
class PipeRows:
    """Some link-pipe rows of the skeleton at one configuration, with their gradients d d_i / dq."""

    distance: np.ndarray   # (k,) clearance of the segment to the pipe's surface [m]
    gradient: np.ndarray   # (k, n) u_i^T J(p_i) [m/rad]
    normal: np.ndarray     # (k, 2) y-z unit normal u_i from the pipe's axis to the closest point p_i
    pipe: np.ndarray       # (k,) 0 the support pipe, 1 the inspected one


def pipe_rows_below(data: pin.Data, g: SkeletonGeometry, sk: Skeleton, limit: float) -> PipeRows:
    """The link-pipe rows of ``g`` whose clearance is below ``limit`` [m] (exempt rows never are).

    Their gradients are formed for those rows only; ``data`` as for :func:`clearances`.
    """
    m2 = 2 * len(sk.seg_joint)
    rows = np.flatnonzero(g.clearance[:m2] < limit)
    normals, gradient = _row_gradients(data, g, sk, rows)
    return PipeRows(g.clearance.take(rows), gradient, normals[:, 1:], rows % 2)


def avoidance_torques(data: pin.Data, tip: np.ndarray, sk: Skeleton, pipes_yz: np.ndarray,
                      pipe_radius: np.ndarray, B_inv: np.ndarray, params: AvoidanceParams) -> AvoidanceResult:
    """tau_av of eq. (16) for the current placements and joint Jacobians in ``data``.

    ``pipes_yz`` (2, 2): (y, z) in S of the [support, inspected] pipe axes; ``pipe_radius`` (2,);
    ``B_inv`` the inverse joint-space inertia (effective masses).  Needs ``pin.computeJointJacobians``
    (which also places the joints) to have been called.  Gradients are formed for the active rows only.
    """
    g = skeleton_geometry(data, tip, sk, pipes_yz, pipe_radius)
    m2 = 2 * len(sk.seg_joint)
    d = g.clearance.copy()
    np.putmask(d[m2:], g.distance[m2:] <= 1e-9, np.inf)    # coincident axes give no direction
    rows = np.flatnonzero(d < params.d_start)               # h > 0 needs d < d_start
    tau, kp = np.zeros(data.J.shape[1]), 0
    if rows.size:
        k = int(np.searchsorted(rows, m2))
        h = np.concatenate((_pipe_profile(d.take(rows[:k]), params), _self_profile(d.take(rows[k:]), params)))
        on = h > 0.0
        kp = int(np.count_nonzero(on[:k]))
        if not on.all():
            rows, h = rows[on], h[on]
    if rows.size:
        _, T = _row_gradients(data, g, sk, rows)
        inv_mass = np.einsum('ij,ij->i', T @ B_inv, T)     # n_i^T J_i B^-1 J_i^T n_i
        mass = np.minimum(1.0 / np.maximum(inv_mass, 1e-12), params.max_effective_mass)
        tau = (mass * h) @ T                                # sum_i J_i^T f_i
    return AvoidanceResult(tau, g.clearance[:m2].reshape(-1, 2), g.clearance[m2:], kp, len(rows) - kp, g)


def min_clearances(data: pin.Data, tip: np.ndarray, sk: Skeleton, pipes_yz: np.ndarray, pipe_radius: np.ndarray
                   ) -> tuple[float, float]:
    """The smallest link-pipe and link-link clearances [m] of the skeleton (eq. (16)'s distances).

    Without the gradients and torques of eq. (16): needs only the placements in ``data``
    (``pin.forwardKinematics``); equal to :attr:`AvoidanceResult.min_pipe_distance` and
    :attr:`AvoidanceResult.min_self_distance`.
    """
    g = skeleton_geometry(data, tip, sk, pipes_yz, pipe_radius)
    m2 = 2 * len(sk.seg_joint)
    pairs = g.clearance[m2:]
    return float(g.clearance[:m2].min()), float(pairs.min()) if pairs.size else float('inf')


def point_jacobians_transpose(data: pin.Data, links: np.ndarray, points: np.ndarray, directions: np.ndarray
                              ) -> np.ndarray:
    """Rows J_p^T u (k, n) for unit forces u (k, 3) at points p (k, 3) in S on the given links.

    The links are Pinocchio joint ids of a serial chain: joint j transmits the spatial force (u, p x u)
    iff j <= link.
    """
    w = np.hstack([directions, cross(points, directions)])
    n = data.J.shape[1]
    return (w @ data.J) * (np.arange(1, n + 1)[None, :] <= links[:, None])

