"""The d0 guarantee: a control-barrier filter on the arm's commanded acceleration (not in the paper).

Eq. (16) is a soft priority: a repulsion of about 1 m/s^2 at d0 in the null space of the E-E and rover
tasks, which the posture task and the arm's dynamics can override.  After a large start tilt the arm's
body drifted up to 12 mm closer to a pipe than its whole-arm reference and broke d0 (docs/RACKS.md).
This filter makes d0 a constraint instead.  For every link-pipe clearance d_i below ``watch_distance``,
the commanded acceleration must satisfy the second-order exponential barrier (d_safe = d0 + ``margin``)

    d_i'' + 2 lam d_i' + lam^2 (d_i - d_safe) >= 0,

which keeps d_i >= d_safe for all later time when it holds at every instant from a state with
d_i >= d_safe and d_i' >= -lam (d_i - d_safe) (critically damped: d_i - d_safe can decay no faster than
(1 + lam t) exp(-lam t)).  Here d_i' = g_i q' + n_i . c_k' (g_i
the clearance's gradient, the pipe centre c_k moving in S as the rover rolls) and d_i'' = g_i q''.  The
curvature terms (J' q' and the turning of the normal) are dropped: about v^2 / r, below 0.1 m/s^2 for
the links' speeds near the pipes (< 0.1 m/s) about pipes of r ~ 0.1 m (an estimate); the margin
d_safe - d0 covers them and the zero-order hold of one control period.

**The rate.**  The barrier keeps d_safe from the states with h = d_i - d_safe >= 0 and h' >= -lam h: a
link that closes faster than lam h is already past braking by the barrier's profile.  At lam = 20 1/s a
link 4 mm from d_safe closing at more than 8 cm/s is such a state, and the runs bring links within 3-4 mm
at 4-10 cm/s; the larger lam admits them and brakes later and harder.  Its upper end is the discrete time
below.

**In discrete time.**  The arm controller holds q'' over a control period Ts.  A clearance held at the
barrier's bound, h'' = -2 lam h' - lam^2 h, then follows (h, h')_{k+1} = A (h, h')_k with, for x = lam Ts,

    A = [[1 - x^2 / 2, Ts (1 - x)], [-x^2 / Ts, 1 - 2 x]],   det A = 1 - 2 x + x^2 / 2,

whose eigenvalues are real for every x > 0 (the discriminant is x^3 (2 + x / 4)).  For x <= 2 - sqrt(2)
(det A >= 0) both lie in [0, 1): no path crosses d_safe more than once.  Beyond, one is negative, an
alternating mode about d_safe; from x = 1 on it is below -1 and the held barrier diverges.  The default
lam = 58 1/s is just within 2 - sqrt(2) at Ts = 10 ms
(:data:`piperack.core.arm_params.MONOTONE_BARRIER_STEP`; ``HybridParams.validate`` refuses a rate beyond
it).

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
from piperack.core.avoidance import PipeRows

PENALTY = 1.0e3      # rho [kg]: the rows' penalty as an effective mass, far above any link's: nearly hard rows
TOLERANCE = 1.0e-9   # OSQP's absolute and relative tolerances on the dual


@dataclass(frozen=True)
class BarrierRows:
    """The constrained rows at one step: G q'' >= rhs."""

    gradient: np.ndarray   # (k, n) g_i = d d_i / dq [m/rad]
    rhs: np.ndarray        # (k,) -2 lam d_i' - lam^2 (d_i - d_safe) [m/s^2]
    distance: np.ndarray   # (k,) d_i [m]
    rate: np.ndarray       # (k,) d_i' [m/s]


def barrier_rows(rows: PipeRows, dq: np.ndarray, pipe_velocity: np.ndarray, d_safe: float, params: BarrierParams
                 ) -> BarrierRows:
    """The barrier bounds toward ``d_safe`` [m] of the link-pipe ``rows``.

    ``rows``: those below ``params.watch_distance`` (:func:`piperack.core.avoidance.pipe_rows_below`).

    ``pipe_velocity`` (2, 2): the y-z velocity in S of the [support, inspected] pipe axes [m/s] (the
    rover's roll rate moves them); ``rows.normal`` points from the axis to the link.
    """
    # d_i = |p_i - c_k| - radii, so d_i' = g_i q' - n_i . c_k'
    rate = rows.gradient @ dq - np.einsum('ij,ij->i', rows.normal, pipe_velocity[rows.pipe])
    lam = params.rate
    return BarrierRows(rows.gradient, -2.0 * lam * rate - lam * lam * (rows.distance - d_safe), rows.distance, rate)


def violated(rows: BarrierRows, ddq: np.ndarray) -> bool:
    """True when the acceleration ``ddq`` fails a row (and :func:`barrier_filter` would change it)."""
    return bool((rows.rhs - rows.gradient @ ddq > 0.0).any())


def barrier_filter(ddq: np.ndarray, B_inv: np.ndarray, rows: BarrierRows, max_change: float = np.inf
                   ) -> tuple[np.ndarray, int]:
    """The acceleration q'' meeting the barrier rows (module text), and the number of rows that bind.

    ``B_inv``: the inverse joint-space inertia, or its restriction to the null space of a task J,
    B^-1 - J# J B^-1 (J# = B^-1 J' (J B^-1 J')^-1): then the change leaves J q'' as it is.  ``ddq``
    itself when no row is violated.  The change is clamped to ``max_change`` per joint
    [rad/s^2], as eq. (16)'s repulsion is: rows the arm cannot meet must not fling it.  A QP that
    returns no finite answer gives ``ddq`` itself and -1 (the caller says so; the step goes on).
    """
    if not violated(rows, ddq):
        return ddq, 0
    deficit = rows.rhs - rows.gradient @ ddq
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
