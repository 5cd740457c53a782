"""What the arm's own motion can do to theta when the wheels are saturated (Sec. 6-7.2).

The paper claims that "the stabilization task leverages the ... snake-like arm's dynamics" when the wheel
torques saturate).  Derivation and the measured consequences: docs/STABILIZATION.md, "The bound".

About the support pipe's axis (the line along x through o; the normal forces of the pipe on the wheels
pass through it) only gravity and the wheels' traction have a moment, so the whole robot's angular
momentum about the axis obeys

    H' = M g L sin(theta) + (R_p / R_w) (tau_w1 + tau_w2),     H = I_pipe(q) phi' + A_o(q) q',

phi the rover's roll, A_o the arm's momentum row (:func:`piperack.core.stabilization_task.arm_moment`,
relative to S).  The arm cannot change H; what it can change is where the whole CoM is for a given H.
With theta = phi + theta_S(q) (theta_S the CoM angle in S) and phi' = (H - A_o q') / I_pipe,

    theta' = H / I_pipe + e(q) q',     e = d theta_S / dq - A_o / I_pipe                    (IM-1)

so e q' is the rate at which internal motion moves the CoM at a given momentum: the static shift of the
CoM (d theta_S / dq, positive) minus the roll it causes (A_o / I_pipe).  Moving the arm's mass sideways
high above the axis makes the second term the larger: the CoM ends up further downhill.  With joint
speeds bounded by v_max and the E-E task holding J q' = 0, the largest rate is the linear programme

    max e q'  s.t.  J q' = 0,  |q'_i| <= v_max                                              (IM-2)

(:func:`max_internal_angle_rate`); it bounds how far the arm can carry theta back against a saturated
wheel pair in a given time.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from piperack.core import model as rm
from piperack.core.model import ModelData, RobotModel


@dataclass(frozen=True)
class InternalMotion:
    """theta_S (CoM angle in S about o) [rad], d theta_S / dq and e of (IM-1) [rad per rad], (n,) each."""

    theta_s: float
    dtheta_dq: np.ndarray
    e: np.ndarray


def internal_angle_jacobian(robot: RobotModel, data: ModelData, q: np.ndarray, pipe_center: np.ndarray,
                            A_o: np.ndarray, I_pipe: float) -> InternalMotion:
    """e(q) of (IM-1) for the arm at ``q``.

    ``pipe_center`` is o in S [m], ``A_o`` the arm's momentum row about the pipe axis [kg m^2] and
    ``I_pipe`` the whole robot's inertia about it [kg m^2].
    """
    d = rm.robot_com(robot, data, q) - pipe_center
    Jc = rm.robot_com_jacobian(robot, data, q)
    r2 = d[1] ** 2 + d[2] ** 2
    # theta_S = atan2(-d_y, d_z), the convention of piperack.core.geometry.com_angle
    dtheta = (-d[2] * Jc[1] + d[1] * Jc[2]) / r2
    return InternalMotion(float(np.arctan2(-d[1], d[2])), dtheta, dtheta - np.asarray(A_o) / I_pipe)


def max_internal_angle_rate(e: np.ndarray, J: np.ndarray | None, v_max: np.ndarray) -> float:
    """(IM-2): the largest |e q'| [rad/s] over the joint rates that keep the task.

    Over |q'_i| <= ``v_max`` [rad/s] with J q' = 0 (``J`` None: the arm free).
    """
    bounds = list(zip(-np.asarray(v_max, dtype=float), np.asarray(v_max, dtype=float)))
    A_eq = None if J is None else np.asarray(J, dtype=float)
    b_eq = None if A_eq is None else np.zeros(A_eq.shape[0])
    # The feasible set is symmetric (q' -> -q'), so max e q' is also max |e q'|: one LP.
    res = linprog(-np.asarray(e, dtype=float), A_eq=A_eq, b_eq=b_eq, bounds=bounds, method='highs')
    if res.status != 0:
        raise RuntimeError(f'internal-motion LP failed: {res.message}')
    return max(float(-res.fun), 0.0)
