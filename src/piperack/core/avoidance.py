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
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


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
    xi = (p.d_start - np.asarray(d, dtype=float)) / (p.d_start - p.d0)
    return np.where(xi > 0.0, p.k1_pipe * np.expm1(p.k2_pipe * np.maximum(xi, 0.0)), 0.0)


def self_amplitude(d: np.ndarray, p: AvoidanceParams) -> np.ndarray:
    """Sigmoid profile h(d) for link-link pairs [m/s^2], exactly zero at and beyond d_start."""
    d = np.asarray(d, dtype=float)
    dm = 0.5 * (p.d0 + p.d_start)
    s_start = 1.0 / (1.0 + np.exp(p.k2_self * (p.d_start - dm)))
    s = 1.0 / (1.0 + np.exp(np.clip(p.k2_self * (d - dm), -60.0, 60.0)))
    return np.where(d < p.d_start, p.k1_self * (s - s_start) / (1.0 - s_start), 0.0)


@dataclass(frozen=True)
class Skeleton:
    """Which links carry capsules and which pairs are checked (fixed for a model)."""

    seg_joint: np.ndarray    # (m,) Pinocchio joint id of the link carrying segment s (its start joint)
    radius: np.ndarray       # (m,) capsule radius of segment s [m]
    pair_a: np.ndarray       # (p,) self pairs: segment indices a < b
    pair_b: np.ndarray
    inspected_ok: np.ndarray  # (m,) bool: segment checked against the inspected pipe


def build_skeleton(arm: pin.Model, params: AvoidanceParams) -> Skeleton:
    """Skeleton of a serial arm model (joint k's parent is k-1); the last segment ends at the tip."""
    n = arm.njoints - 1
    if any(arm.parents[j] != j - 1 for j in range(1, arm.njoints)):
        raise ValueError('the skeleton algorithm here assumes a serial chain')
    links = np.arange(2, n + 1)
    a, b = np.triu_indices(len(links), k=params.self_min_separation)
    inspected_ok = links <= n - params.contact_end_links
    radius = np.full(len(links), params.link_radius)
    radius[0], radius[-1] = params.tilt_radius, params.probe_radius
    return Skeleton(links, radius, a, b, inspected_ok)


@dataclass(frozen=True)
class AvoidanceResult:
    """Eq. (16) evaluated at one configuration."""

    tau: np.ndarray               # (n,) sum_i J_i^T f_i [N m]
    pipe_distance: np.ndarray     # (m, 2) clearance of each segment to [support, inspected] pipe [m]
    self_distance: np.ndarray     # (p,) clearance of each checked link pair [m]
    active_pipe: int              # number of active link-pipe repulsions
    active_self: int              # number of active link-link repulsions

    @property
    def min_pipe_distance(self) -> float:
        return float(np.min(self.pipe_distance))

    @property
    def min_self_distance(self) -> float:
        return float(np.min(self.self_distance)) if self.self_distance.size else float('inf')


def segment_points(data: pin.Data, tip: np.ndarray, sk: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """Segment end points (m, 3) in S from the joint placements (after forward kinematics)."""
    origins = np.array([data.oMi[j].translation for j in range(len(data.oMi))])
    starts = origins[sk.seg_joint]
    ends = np.vstack([origins[sk.seg_joint[1:]], tip])
    return starts, ends


def _closest_to_axis(starts: np.ndarray, ends: np.ndarray, center_yz: np.ndarray):
    """Closest point of each segment to a line along x through (y, z) = center: (point, distance)."""
    a, d = starts[:, 1:], ends[:, 1:] - starts[:, 1:]
    dd = np.einsum('ij,ij->i', d, d)
    t = np.clip(np.einsum('ij,ij->i', center_yz - a, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    p = starts + t[:, None] * (ends - starts)
    r = p[:, 1:] - center_yz
    return p, r, np.sqrt(np.einsum('ij,ij->i', r, r))


def segment_segment(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Closest points between segments [p1, q1] and [p2, q2], vectorised over rows (Ericson, 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum('ij,ij->i', d1, d1)
    e = np.einsum('ij,ij->i', d2, d2)
    f = np.einsum('ij,ij->i', d2, r)
    c = np.einsum('ij,ij->i', d1, r)
    b = np.einsum('ij,ij->i', d1, d2)
    denom = a * e - b * b
    tiny = 1e-12
    s = np.where(denom > tiny * a * e, np.clip((b * f - c * e) / np.where(denom > 0, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / np.where(e > tiny, e, 1.0)
    s = np.where(t < 0.0, np.clip(-c / np.where(a > tiny, a, 1.0), 0.0, 1.0), s)
    s = np.where(t > 1.0, np.clip((b - c) / np.where(a > tiny, a, 1.0), 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    return p1 + s[:, None] * d1, p2 + t[:, None] * d2


@dataclass(frozen=True)
class Clearances:
    """Every checked clearance at one configuration, with its gradient d d_i / dq (n,) per row.

    Pipe rows: u_i^T J(p_i), p_i the segment's closest point to the pipe axis, u_i the unit normal from
    the axis in the y-z plane; self rows: u_i^T (J(p_a) - J(p_b)), u_i = (p_a - p_b) / |p_a - p_b|.  A
    distance changes by grad_i . dq dt to first order (the closest points move along the segments only
    to second order).  Unchecked pipe rows (the last links against the inspected pipe) are +inf with a
    zero gradient; coincident self axes get a zero gradient (no direction)."""

    pipe_distance: np.ndarray     # (m, 2) segment s to [support, inspected] pipe surface [m]
    pipe_gradient: np.ndarray     # (m, 2, n) [m/rad]
    self_distance: np.ndarray     # (p,) checked pair [m]
    self_gradient: np.ndarray     # (p, n)
    pipe_normal_dist: np.ndarray  # (m, 2) distance of the closest point to the pipe axis [m]
    self_axis_dist: np.ndarray    # (p,) distance between the pair's axes [m]


def clearances(data: pin.Data, tip: np.ndarray, sk: Skeleton, pipes_yz: np.ndarray, pipe_radius: np.ndarray
               ) -> Clearances:
    """Link-pipe and link-link clearances of the capsule skeleton and their gradients, from the
    placements and joint Jacobians in ``data`` (after ``pin.computeJointJacobians``)."""
    starts, ends = segment_points(data, tip, sk)
    m, n = len(sk.seg_joint), data.J.shape[1]
    pipe_d, axis_d = np.empty((m, 2)), np.empty((m, 2))
    pipe_g = np.zeros((m, 2, n))
    for k in range(2):
        p, r, dist = _closest_to_axis(starts, ends, pipes_yz[k])
        pipe_d[:, k] = dist - pipe_radius[k] - sk.radius
        axis_d[:, k] = dist
        u = np.zeros((m, 3))
        u[:, 1:] = r / np.maximum(dist, 1e-9)[:, None]
        pipe_g[:, k] = point_jacobians_transpose(data, sk.seg_joint, p, u)
        if k == 1:
            pipe_d[~sk.inspected_ok, k] = np.inf
            pipe_g[~sk.inspected_ok, k] = 0.0
    pa, pb = segment_segment(starts[sk.pair_a], ends[sk.pair_a], starts[sk.pair_b], ends[sk.pair_b])
    diff = pa - pb
    cdist = np.sqrt(np.einsum('ij,ij->i', diff, diff))
    self_d = cdist - sk.radius[sk.pair_a] - sk.radius[sk.pair_b]
    u = np.where((cdist > 1e-9)[:, None], diff / np.maximum(cdist, 1e-9)[:, None], 0.0)
    self_g = (point_jacobians_transpose(data, sk.seg_joint[sk.pair_a], pa, u)
              - point_jacobians_transpose(data, sk.seg_joint[sk.pair_b], pb, u))
    return Clearances(pipe_d, pipe_g, self_d, self_g, axis_d, cdist)


def avoidance_torques(data: pin.Data, tip: np.ndarray, sk: Skeleton, pipes_yz: np.ndarray,
                      pipe_radius: np.ndarray, B_inv: np.ndarray, params: AvoidanceParams) -> AvoidanceResult:
    """tau_av of eq. (16) for the current placements and joint Jacobians in ``data``.

    ``pipes_yz`` (2, 2): (y, z) in S of the [support, inspected] pipe axes; ``pipe_radius`` (2,);
    ``B_inv`` the inverse joint-space inertia (effective masses).  Needs ``pin.computeJointJacobians``
    (which also places the joints) to have been called.
    """
    c = clearances(data, tip, sk, pipes_yz, pipe_radius)
    rows, amps = [], []
    h = pipe_amplitude(c.pipe_distance, params)
    on_pipe = h > 0.0
    if np.any(on_pipe):
        rows.append(c.pipe_gradient[on_pipe])
        amps.append(h[on_pipe])
    h = self_amplitude(c.self_distance, params)
    on = (h > 0.0) & (c.self_axis_dist > 1e-9)   # coincident axes give no direction
    if np.any(on):
        rows.append(c.self_gradient[on])
        amps.append(h[on])
    tau = np.zeros(data.J.shape[1])
    if rows:
        T = np.vstack(rows)                                   # (k, n): J_i^T n_i of each repulsion
        inv_mass = np.einsum('ij,jk,ik->i', T, B_inv, T)      # n_i^T J_i B^-1 J_i^T n_i
        mass = np.minimum(1.0 / np.maximum(inv_mass, 1e-12), params.max_effective_mass)
        tau = T.T @ (mass * np.concatenate(amps))
    return AvoidanceResult(tau, c.pipe_distance, c.self_distance, int(np.count_nonzero(on_pipe)),
                           int(np.count_nonzero(on)))


def point_jacobians_transpose(data: pin.Data, links: np.ndarray, points: np.ndarray, directions: np.ndarray
                              ) -> np.ndarray:
    """Rows J_p^T u (k, n) for unit forces u (k, 3) at points p (k, 3) in S on the given links (Pinocchio
    joint ids) of a serial chain: joint j transmits the spatial force (u, p x u) iff j <= link."""
    w = np.hstack([directions, cross_rows(points, directions)])
    n = data.J.shape[1]
    return (w @ data.J) * (np.arange(1, n + 1)[None, :] <= links[:, None])


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b for (k, 3) arrays (np.cross costs more than the arithmetic at these sizes)."""
    return np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])
