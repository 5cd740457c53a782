"""The d0 guarantee: a control-barrier filter on the arm's commanded acceleration (not in the paper).

Eq. (16) is a soft priority: a repulsion of about 1 m/s^2 at d0 in the null space of the E-E and rover
tasks, which the posture task and the arm's dynamics can override.  After a large start tilt the arm's
body drifted up to 12 mm closer to a pipe than its whole-arm reference and broke d0 (docs/RACKS.md).
This filter makes d0 a constraint instead.  For every link-pipe clearance d_i below ``watch_distance``,
the commanded acceleration must satisfy the second-order exponential barrier (d_safe = d0 + ``margin``)

    d_i'' + 2 lam d_i' + lam^2 (d_i - d_safe) >= 0,

which keeps d_i >= d_safe for all later time when it holds at every instant (critically damped:
d_i - d_safe can decay no faster than (1 + lam t) exp(-lam t)).  Here d_i' = g_i q' + n_i . c_k' (g_i
the clearance's gradient, the pipe centre c_k moving in S as the rover rolls) and d_i'' = g_i q''.  The
curvature terms (J' q' and the turning of the normal) are dropped: about v^2 / r, below 0.03 m/s^2 for
the links' speeds of the approach (< 0.05 m/s) about pipes of r ~ 0.1 m (an estimate); the margin
d_safe - d0 covers them and the zero-order hold of one control period.

If the nominal q'' of eq. (17) meets every row it is returned unchanged, bit for bit.  Otherwise q'' becomes
the acceleration closest to it in the inertia metric that meets the rows (Gauss's principle: the least
change of torque, |d tau|^2 in the B^-1 metric):

    min_x  x' B x / 2   s.t.  G x >= r,    q'' = q''_nom + x,

solved as its dual in OSQP, min mu' (G B^-1 G' + I / rho) mu / 2 - r' mu over mu >= 0, x = B^-1 G' mu.
The term I / rho makes the rows soft with a quadratic penalty rho: rows that contradict each other (a
link between two pipes closing on both) give the least-squares compromise instead of no answer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
from scipy import sparse

from piperack.core.arm_params import BarrierParams
from piperack.core.avoidance import Clearances

PENALTY = 1.0e3      # rho [kg]: the rows' penalty as an effective mass, far above any link's: nearly hard rows
TOLERANCE = 1.0e-9   # OSQP's absolute and relative tolerances on the dual


@dataclass(frozen=True)
class BarrierRows:
    """The constrained rows at one step: G q'' >= rhs."""

    gradient: np.ndarray   # (k, n) g_i = d d_i / dq [m/rad]
    rhs: np.ndarray        # (k,) -2 lam d_i' - lam^2 (d_i - d_safe) [m/s^2]
    distance: np.ndarray   # (k,) d_i [m]
    rate: np.ndarray       # (k,) d_i' [m/s]


def barrier_rows(cl: Clearances, dq: np.ndarray, pipe_velocity: np.ndarray, d_safe: float, params: BarrierParams
                 ) -> BarrierRows:
    """The link-pipe rows below ``params.watch_distance`` and their barrier bounds toward ``d_safe`` [m].

    ``pipe_velocity`` (2, 2): the y-z velocity in S of the [support, inspected] pipe axes [m/s] (the
    rover's roll rate moves them); ``cl.pipe_normal`` points from the axis to the link.
    """
    near = cl.pipe_distance < params.watch_distance                    # (m, 2); exempt rows are +inf
    d = cl.pipe_distance[near]
    g = cl.pipe_gradient[near]
    # d_i = |p_i - c_k| - radii, so d_i' = g_i q' - n_i . c_k'
    rate = g @ dq - np.einsum('ij,ij->i', cl.pipe_normal[near], np.broadcast_to(pipe_velocity, near.shape + (2,))[near])
    lam = params.rate
    return BarrierRows(g, -2.0 * lam * rate - lam * lam * (d - d_safe), d, rate)


def barrier_filter(ddq: np.ndarray, B_inv: np.ndarray, rows: BarrierRows, max_change: float = np.inf
                   ) -> tuple[np.ndarray, int]:
    """The acceleration q'' meeting the barrier rows (module text), and the number of rows that bind.

    ``B_inv``: the inverse joint-space inertia, or its restriction to the null space of a task J,
    B^-1 - J# J B^-1 (J# = B^-1 J' (J B^-1 J')^-1): then the change leaves J q'' as it is.  ``ddq``
    itself when no row is violated.  The change is clamped to ``max_change`` per joint
    [rad/s^2], as eq. (16)'s repulsion is: rows the arm cannot meet must not fling it.  A QP that
    returns no finite answer gives ``ddq`` itself and -1 (the caller says so; the step goes on).
    """
    deficit = rows.rhs - rows.gradient @ ddq
    if not (deficit > 0.0).any():
        return ddq, 0
    G = rows.gradient
    GB = G @ B_inv
    M = GB @ G.T + np.eye(len(deficit)) / PENALTY
    solver = osqp.OSQP()
    solver.setup(sparse.csc_matrix(np.triu(M)), -deficit, sparse.identity(len(deficit), format='csc'),
                 np.zeros(len(deficit)), np.full(len(deficit), np.inf), eps_abs=TOLERANCE, eps_rel=TOLERANCE,
                 polishing=True, verbose=False)
    result = solver.solve(raise_error=False)
    mu = np.maximum(np.asarray(result.x, dtype=float), 0.0)
    if not np.all(np.isfinite(mu)):
        return ddq, -1
    change = GB.T @ mu
    peak = float(np.abs(change).max())
    if peak > max_change:
        change *= max_change / peak
    return ddq + change, int(np.count_nonzero(mu > 0.0))
