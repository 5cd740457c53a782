"""Prioritised redundancy resolution of Section 7.2: eqs. (15) and (17).

After Siciliano-Slotine [34] and Antonelli [35], at the acceleration level with the dynamically
consistent (inertia-weighted) inverse.

For a task Jacobian J (m x n) and the joint-space inertia B (n x n):

- task-space inertia  Lambda = (J B^-1 J^T)^-1                      (m x m, [kg] / [kg m^2])
- weighted inverse    J# = B^-1 J^T Lambda                          (n x m), eq. (13)
- null-space projector N = I_n - J# J                              (n x n), eq. (15)

N is the dynamically consistent projector: J N = 0 and N B^-1 = B^-1 N^T, so an acceleration N u never
changes the task acceleration J q'' (to rounding) and a torque B N u never produces one either.

Near singularities Lambda is computed by selectively damped least squares: with
J B^-1 J^T = V diag(s_i) V^T (s_i = sigma_i^2, sigma_i the singular values of J B^-1/2),
Lambda = V diag(1 / (s_i + mu_i^2)) V^T, mu_i^2 = mu_max^2 (1 - (sigma_i / eps)^2) for sigma_i < eps and 0
otherwise.  Only the directions that are nearly singular are damped, so a well-conditioned task is
solved exactly.  The condition number sigma_max / sigma_min and the largest mu_i^2 are reported.

Priorities (eq. 17): the level-k task with Jacobian A_k is solved in the null space of the augmented
Jacobian J_aug = [J_1; ...; J_{k-1}] of all higher levels (Antonelli [35]), so it cannot disturb any
of them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import get_lapack_funcs


@dataclass(frozen=True)
class TaskInverse:
    """Damped task-space inertia of one (possibly augmented) task and what the damping did."""

    Lambda: np.ndarray       # (m, m) damped (J B^-1 J^T)^-1
    pinv: np.ndarray         # (n, m) J# = B^-1 J^T Lambda
    condition: float         # sigma_max / sigma_min of J B^-1/2 (inf if rank-deficient)
    damping: float           # largest mu_i^2 applied (0 when the task is well conditioned)


# LAPACK's symmetric eigensolver called directly: numpy.linalg.eigh runs the same routine (dsyevd)
# behind several microseconds of Python checks per call, which dominate at these sizes.
_syevd = get_lapack_funcs('syevd', (np.zeros(1),))


def damped_task_inverse(J: np.ndarray, B_inv: np.ndarray, eps: float, max_damping: float) -> TaskInverse:
    """Lambda and J# of a task (see the module docstring).

    ``eps`` is the singular-value threshold of J B^-1/2 below which damping starts, ``max_damping`` the
    mu_max^2 reached at sigma = 0.
    """
    BJt = B_inv @ J.T
    M = J @ BJt
    if M.shape == (1, 1):
        lam, mu2, condition = _damped_scalar(float(M[0, 0]), eps, max_damping)
        return TaskInverse(np.array([[lam]]), BJt * lam, condition, mu2)
    s, V, info = _syevd(M, compute_v=1, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f'eigenvalues of J B^-1 J^T did not converge (LAPACK info {info})')
    s = np.maximum(s, 0.0)
    sigma = np.sqrt(s)
    condition = float(sigma[-1] / sigma[0]) if sigma[0] > 0.0 else float('inf')
    if sigma[0] >= eps:                  # ascending: no direction is damped, Lambda = (J B^-1 J^T)^-1
        Lam = (V / s) @ V.T
        return TaskInverse(Lam, BJt @ Lam, condition, 0.0)
    damping = np.where(sigma < eps, max_damping * (1.0 - (sigma / eps) ** 2), 0.0)   # eps > sigma_min >= 0
    Lam = (V / (s + damping)) @ V.T
    return TaskInverse(Lam, BJt @ Lam, condition, float(damping.max()))


def _damped_scalar(m: float, eps: float, max_damping: float) -> tuple[float, float, float]:
    """The one-row case of :func:`damped_task_inverse` for m = J B^-1 J^T: (Lambda, mu^2, condition)."""
    s = max(m, 0.0)
    sigma = math.sqrt(s)
    mu2 = max_damping * (1.0 - (sigma / eps) * (sigma / eps)) if sigma < eps else 0.0   # sigma >= 0: eps > 0
    # eps = 0 and a zero row: no inverse; the pseudo-inverse's convention (the task cannot act: 0)
    lam = 1.0 / (s + mu2) if s + mu2 > 0.0 else 0.0
    return lam, mu2, 1.0 if sigma > 0.0 else float('inf')


def weighted_pseudo_inverse(J: np.ndarray, B_inv: np.ndarray) -> np.ndarray:
    """J# = B^-1 J^T (J B^-1 J^T)^-1, undamped (J of full row rank)."""
    BJt = B_inv @ J.T
    return BJt @ np.linalg.inv(J @ BJt)


def null_space_projector(J: np.ndarray, J_pinv: np.ndarray) -> np.ndarray:
    """N = I - J# J (eq. 15)."""
    return np.eye(J.shape[1]) - J_pinv @ J


def augmented_jacobian(*jacobians: np.ndarray) -> np.ndarray:
    """J_aug = [J_1; J_2; ...] of the higher-priority tasks (eq. 17, Antonelli [35])."""
    return np.vstack(jacobians)


@dataclass(frozen=True)
class SecondaryTask:
    """Joint acceleration of a lower-priority task in the null space N of the levels above it."""

    ddq: np.ndarray          # (n,) = N u'' (the projected term of eq. 15)
    damping: float           # mu^2 used for the projected task inverse
    condition: float         # conditioning of the projected task A N


def solve_in_null_space(A: np.ndarray, task_acc: np.ndarray, ddq_above: np.ndarray, N: np.ndarray,
                        B_inv: np.ndarray, eps: float, max_damping: float) -> SecondaryTask:
    """Acceleration that makes A q'' = ``task_acc`` as far as the null space N allows (Antonelli [35]).

    With A-bar = A N (the task restricted to the null space), the minimum-kinetic-energy correction is
    N B^-1 A-bar^T (A-bar B^-1 A-bar^T)^-1 (task_acc - A q''_above); N B^-1 = B^-1 N^T makes
    A-bar B^-1 A-bar^T = A N B^-1 A^T.  The result lies in the range of N, so every higher-priority
    task acceleration is unchanged.
    """
    A_bar = A @ N
    if len(A) == 1:   # a scalar task (the rover task): Lambda-bar is 1 / (a-bar B^-1 a-bar^T + mu^2)
        lam, mu2, condition = _damped_scalar(float(A_bar[0] @ (B_inv @ A_bar[0])), eps, max_damping)
        ddq = N @ (B_inv @ (A[0] * (lam * (float(task_acc[0]) - float(A[0] @ ddq_above)))))
        return SecondaryTask(ddq, mu2, condition)
    inv = damped_task_inverse(A_bar, B_inv, eps, max_damping)
    ddq = N @ (B_inv @ (A.T @ (inv.Lambda @ (task_acc - A @ ddq_above))))
    return SecondaryTask(ddq, inv.damping, inv.condition)
