"""Priority 2 of Section 7.2: the arm helps the MPC stabilise the rover, for real.

The paper's term u_stab = B^-1 J^T P F_p is projected by the E-E null-space projector I - J# J, and
(I - J# J) B^-1 J^T = B^-1 J^T - B^-1 J^T Lambda (J B^-1 J^T) = 0 identically: it never moves the arm
(:func:`paper_stabilizing_term`, kept only so that a test can show it).  Our secondary task has its own
Jacobian.  Derivation and choices: docs/STABILIZATION.md.  Summary, all in S, moments about the support
pipe's axis (the line along x through the pipe centre o) positive about +x [N m]:

- the arm exerts on the rover y = sigma + rho + chi, the sum of
  - sigma(q) = x . ((c - o) x m_a g_S): the static moment of the arm's weight (c the arm CoM, m_a its
    mass, g_S gravity in S for the current roll);
  - rho = -x . d/dt k_o: the reaction of accelerating the arm, k_o = k_G + (c - o) x m_a c' its angular
    momentum about o relative to S; rho = -(A_o q'' + b_o), A_o = x . (A_G,ang + [c - o]x A_G,lin) from
    the centroidal momentum matrix A_G (``pin.ccrba``), b_o its velocity term
    (``pin.computeCentroidalMomentumTimeVariation`` with q'' = 0);
  - chi: the moment of the contact wrench on the probe, transmitted through the arm.
  y is the moment part of the base reaction wrench of RNEA (tested against ``pin.rnea``).
- task: the arm shifts its weight at the rate the MPC asks for, sigma'* = k_r M*, M* = L u1 (F_p's
  moment about the pipe axis): sigma'' = -k_d (sigma' - k_r M*), with the task Jacobian
  J_sigma = x . (J_c(:, j) x m_a g_S) and sigma'' = J_sigma q'' + x . (c''|_{q''=0} x m_a g_S); the
  static moment therefore integrates the MPC's request for as long as the MPC needs it, and the arm
  keeps its posture's moment (sigma' -> 0) when the MPC asks for nothing.  The task acceleration is
  solved in the null space of the E-E task (:mod:`redundancy`).
- reaction and wheels: moving mass that sits above the pipe axis towards the uphill side needs an
  uphill acceleration whose reaction first tips the rover further (the cart-table effect; docs/ROBOT.md,
  "Measured plant facts").  The reaction the task's acceleration produces, delta rho = -A_o q''_2, is
  predicted and the task acceleration scaled down so that |delta rho| never exceeds the wheels'
  remaining authority H = (R_p / R_w) sum_k (tau_max - |tau_wk|) at the MPC's current wheel torques.
- contact assist (off by default): with the probe pressing on pipe 2, the MPC's moment is realised
  through the pressing force, which the pipe returns as an external moment (:func:`contact_force_change`);
  internal motion alone cannot hold a rover the wheels cannot (:mod:`piperack.core.internal_motion`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from piperack.core.arm_params import StabilizationParams
from piperack.core.redundancy import SecondaryTask, solve_in_null_space


@dataclass(frozen=True)
class StabilizationRequest:
    """What the MPC asks of the arm.

    The moment M* = L u1 about the pipe axis [N m] and the wheel torques it applies now [N m] (to know
    how much reaction the wheels can still absorb).
    """

    moment: float = 0.0
    wheel_torques: tuple[float, float] = (0.0, 0.0)
    wheel_torque_limit: float = 1.0
    pipe_to_wheel_ratio: float = 0.1368 / 0.035   # R_p / R_w

    @property
    def wheel_headroom(self) -> float:
        """H = (R_p / R_w) sum_k (tau_max - |tau_wk|) >= 0, generalised torque about the pipe [N m]."""
        spare = sum(max(self.wheel_torque_limit - abs(t), 0.0) for t in self.wheel_torques)
        return self.pipe_to_wheel_ratio * spare


@dataclass(frozen=True)
class ArmMoment:
    """The arm's moment on the rover about the pipe axis and the task's Jacobians (one instant)."""

    sigma: float             # static moment of the arm's weight [N m]
    sigma_dot: float         # J_sigma q' [N m / s]
    J_sigma: np.ndarray      # (n,) d sigma / dq [N m / rad]
    sigma_bias: float        # sigma'' at q'' = 0 [N m / s^2]
    A_o: np.ndarray          # (n,) d k_o' / d q'' (rho = -(A_o q'' + b_o))
    b_o: float               # k_o' at q'' = 0 [N m]

    def reaction(self, ddq: np.ndarray) -> float:
        """rho(q'') = -x . d/dt k_o: the moment on the rover of accelerating the arm [N m]."""
        return -(float(self.A_o @ ddq) + self.b_o)


def arm_moment(arm: pin.Model, data: pin.Data, q: np.ndarray, dq: np.ndarray, pipe_center: np.ndarray
               ) -> ArmMoment:
    """sigma, rho's coefficients and J_sigma about the pipe axis through ``pipe_center`` (3-vector in S).

    Reads gravity from ``arm.gravity`` (set for the current roll by the caller) and overwrites the
    kinematic quantities in ``data`` (forward kinematics with q'' = 0).
    """
    g = arm.gravity.linear
    pin.ccrba(arm, data, q, dq)
    Ag = data.Ag
    c = data.com[0].copy()
    r = c - pipe_center
    pin.computeCentroidalMomentumTimeVariation(arm, data, q, dq, np.zeros(arm.nv))
    dh = data.dhg
    pin.centerOfMass(arm, data, q, dq, np.zeros(arm.nv))
    mass = data.mass[0]
    a0 = data.acom[0]
    Jc = pin.jacobianCenterOfMass(arm, data, q, False)
    G = mass * g
    sigma = float(r[1] * G[2] - r[2] * G[1])
    J_sigma = Jc[1] * G[2] - Jc[2] * G[1]
    A_o = Ag[3] + r[1] * Ag[2] - r[2] * Ag[1]
    b_o = float(dh.angular[0] + r[1] * dh.linear[2] - r[2] * dh.linear[1])
    return ArmMoment(sigma, float(J_sigma @ dq), J_sigma, float(a0[1] * G[2] - a0[2] * G[1]), A_o, b_o)


@dataclass(frozen=True)
class StabilizationResult:
    """The priority-2 acceleration of one step and the quantities it was computed from."""

    ddq: np.ndarray          # (n,) the projected priority-2 acceleration N u'' of eq. (15)
    sigma_acc_des: float     # sigma''_des [N m / s^2]
    scale: float             # reaction limit factor in [0, 1]
    reaction: float          # delta rho produced by ``ddq`` [N m]
    task: SecondaryTask


def stabilization_acceleration(moment: ArmMoment, request: StabilizationRequest, params: StabilizationParams,
                               ddq_above: np.ndarray, N: np.ndarray, B_inv: np.ndarray) -> StabilizationResult:
    """Priority-2 joint acceleration: sigma'' = -k_d (sigma' - k_r M*).

    In the null space N of the E-E task, scaled so that its reaction on the rover stays within the
    wheels' headroom.
    """
    acc = -params.k_d * (moment.sigma_dot - params.k_r * request.moment)
    acc = float(np.clip(acc, -params.max_acceleration, params.max_acceleration))
    task = solve_in_null_space(moment.J_sigma[None, :], np.array([acc - moment.sigma_bias]), ddq_above, N,
                               B_inv, params.singular_threshold, params.max_damping)
    reaction = -float(moment.A_o @ task.ddq)
    headroom = request.wheel_headroom
    scale = 1.0 if abs(reaction) <= headroom else headroom / abs(reaction)
    return StabilizationResult(scale * task.ddq, acc, scale, scale * reaction, task)


def pressing_lever(tip: np.ndarray, probe_z: np.ndarray, pipe_center: np.ndarray) -> float:
    """Lever of the pressing force about the support pipe: ell = x . ((p_tip - o) x (-z_B)) [m].

    The moment about the support pipe's axis on the robot per newton of pressing force (the pipe pushes
    the probe back along -z_B); all vectors in S.
    """
    r = np.asarray(tip, dtype=float) - np.asarray(pipe_center, dtype=float)
    return float(-(r[1] * probe_z[2] - r[2] * probe_z[1]))


def contact_force_change(moment: float, lever: float, f_des: float, params: StabilizationParams) -> float:
    """Delta f [N] of the contact assist.

    The change of the pressing force whose moment on the rover is the MPC's request M* = L u1 (Delta f =
    M* / ell), kept within |Delta f| <= contact_max_change, and never lowering the force below
    contact_min_force (a reference already below it is left as it is).  With the probe in contact this is
    u_stab = B^-1 J^T P F_p of Sec. 7.2 read literally: a force along the force-controlled axis of P that
    the pipe pushes back, an external moment on the robot (docs/STABILIZATION.md, "Contact assist").
    """
    if abs(lever) < params.min_lever:
        return 0.0
    low = max(params.contact_min_force - f_des, -params.contact_max_change)
    return float(np.clip(moment / lever, min(low, 0.0), params.contact_max_change))


def paper_stabilizing_term(J: np.ndarray, B_inv: np.ndarray, P: np.ndarray, F_p: np.ndarray) -> np.ndarray:
    """The paper's literal u_stab = B^-1 J^T P F_p (Sec. 7.2), with F_p a 6-D wrench in the E-E frame."""
    return B_inv @ (J.T @ (P @ F_p))
