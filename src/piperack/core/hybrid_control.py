"""Hybrid motion/force control with prioritised redundancy resolution, Section 7, eqs. (11)-(17).

One controller step maps the arm state (q, q'), the rover's roll and roll rate, the desired E-E motion
(a :class:`~piperack.core.trajectory.TrajectorySample`), the desired probe force, the MPC's request and
the measured probe wrench to joint torques.  Everything is computed in the arm model's frame S (the
rover body) and the probe-tip frame B, with Pinocchio's [linear; angular] order.  docs/HYBRID_CONTROL.md
gives the derivation and every decision where the paper is silent or wrong; in brief:

- (11) P = diag(1, 1, 1 - lambda, 1, 1, 1) in B (z linear = the probing axis = element 2), lambda a
  cosine step of the probe tip's distance to the inspected pipe's surface, optionally low-passed.
- (13) u_v = J# (P (V'_ref + K_D (V_ref - V_b) + K_P log6(T_b^-1 T_bd)) - J' q'), J = J_b (LOCAL),
  J# = B^-1 J^T Lambda, Lambda = (J B^-1 J^T)^-1 damped near singularities (:mod:`redundancy`);
  V_ref = Ad_X V_d (X = T_b^-1 T_bd) and V'_ref = Ad_X V'_d - V_b x V_ref, its exact time derivative;
  J' q' is Pinocchio's frame acceleration at q'' = 0.
- (12) tau_fc = J^T (I - P) F_des + J^T Lambda (I - P) (K_Pf e_F + K_If int e_F): the force feed-forward
  through the statics, the PI correction as an acceleration through Lambda (the paper multiplies the
  feed-forward by Lambda too, which is not dimensionally consistent).  Anti-windup: the integral runs
  only at lambda = 1, is frozen while any torque saturates and reset when lambda reaches 0 (contact
  lost).
- (15), (17) q'' = u_v + N_1 u_stab + N_aug (u_av + u_post): priority 2 is the rover-stabilising task
  of :mod:`stabilization_task`, priority 3 the avoidance of :mod:`avoidance` plus the posture task, in
  the null space of J_aug = [J_b; J_sigma].  The posture task is u_post = K_Pq (q_ref - q) +
  K_Dq (q'_ref - q') toward the whole-arm reference of :mod:`arm_reference` when one is set, else
  -K_Dq q' (a damping of the remaining self-motion).
- (14) tau = B q'' + h + tau_fc, clipped to the URDF effort limits (or an override).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import get_lapack_funcs

from piperack.core.arm_params import HybridParams
from piperack.core.arm_reference import ArmReference, rover_pose
from piperack.core.avoidance import AvoidanceResult, avoidance_torques, build_skeleton, pipe_rows_below
from piperack.core.clearance_barrier import BarrierRows, barrier_filter, barrier_rows, violated
from piperack.core.model import GRAVITY, RobotModel, create_data
from piperack.core.params import RackParams, RoverParams
from piperack.core.redundancy import augmented_jacobian, damped_task_inverse, null_space_projector
from piperack.core.stabilization_task import (
    ArmMoment,
    StabilizationRequest,
    arm_moment,
    contact_force_change,
    pressing_lever,
    stabilization_acceleration,
)
from piperack.core.trajectory import TrajectorySample

FORCE_AXIS = 2  # z linear of B in [v; w] order: the probing direction
def cosine_step(d: float, d_contact: float, d_free: float) -> float:
    """The contact blend lambda(d) of the selection matrix, from the surface distance d.

    1 for d <= d_contact, 0 for d >= d_free, 0.5 (1 + cos(pi (d - d_c) / (d_f - d_c))) in between (C^1:
    zero slope at both ends).
    """
    if d <= d_contact:
        return 1.0
    if d >= d_free:
        return 0.0
    return 0.5 * (1.0 + math.cos(math.pi * (d - d_contact) / (d_free - d_contact)))


def selection_matrix(lam: float) -> np.ndarray:
    """P of eq. (11) in our [v; w] order: diag(1, 1, 1 - lambda, 1, 1, 1)."""
    P = np.eye(6)
    P[FORCE_AXIS, FORCE_AXIS] = 1.0 - lam
    return P


@dataclass(frozen=True)
class HybridState:
    """Controller memory carried from one step to the next."""

    force_integral: float = 0.0          # int e_F dt along the probing axis [N s]
    lam: float = 0.0
    moment_offset: float = 0.0           # int k_r M* dt: the rover task's shift of sigma off sigma(q_ref) [N m]
    contact: bool = False                # the force latch: contact established by the measured force
    roll: float = math.nan               # filtered rover roll [rad] (nan: none yet)
    roll_rate: float = 0.0               # the roll rate of the previous step [rad/s]


@dataclass(frozen=True)
class Diagnostics:
    """One step's diagnostics of the hybrid controller (the /arm/status fields)."""

    lam: float
    surface_distance: float              # probe tip to inspected pipe surface [m]
    roll: float                          # the filtered roll the step used [rad]
    f_des: float                         # pressing force wanted [N]
    f_meas: float                        # pressing force measured [N]
    ee_pos_err: float                    # ||p_d - p|| [m]
    ee_rot_err: float                    # ||log3(R^T R_d)|| [rad]
    cond_J: float                        # condition number of J B^-1/2
    damping: float                       # mu^2 applied to the E-E task
    min_obstacle_distance: float         # link-pipe clearance [m]
    min_self_distance: float             # link-link clearance [m]
    saturated: bool
    active_tasks: tuple[str, ...]
    arm_moment: float                    # predicted moment of the arm on the rover about the pipe axis [N m]
    static_moment: float                 # sigma, its static (gravity) part [N m]
    stabilization_scale: float           # reaction-limit factor of the priority-2 task
    f_assist: float = 0.0                # contact assist: pressing force added to f_des [N]
    barrier_rows: int = 0                # clearances the d0 barrier held this step; -1: its QP failed


@dataclass(frozen=True)
class HybridOutput:
    """One step's result: the joint torques, the controller's memory for the next step, its diagnostics."""

    tau: np.ndarray                      # (n,) joint torques [N m]
    state: HybridState
    diagnostics: Diagnostics
    ddq: np.ndarray                      # (n,) commanded acceleration q'' of eq. (17)


class HybridController:
    """Eqs. (11)-(17) for one arm.

    Holds only reusable Pinocchio/numpy workspaces (no control memory: that travels in
    :class:`HybridState`), so ``step`` is deterministic.
    """

    def __init__(self, robot: RobotModel, rover: RoverParams, rack: RackParams,
                 params: HybridParams = HybridParams(), posture: ArmReference | None = None):
        self.robot, self.rover, self.rack, self.params = robot, rover, rack, params
        # The step writes the roll's gravity into the model it calls Pinocchio with (Pinocchio reads
        # gravity from the model, not the data): a private copy, so the shared RobotModel.arm, which
        # other users of the same RobotModel read, never changes under them.
        self.arm = pin.Model(robot.arm)
        self.data = create_data(robot).arm
        self.set_posture_reference(posture)
        self.skeleton = build_skeleton(self.arm, params.avoidance)
        self.limit = (np.full(robot.n, params.torque_limit) if params.torque_limit > 0.0
                      else np.array(robot.effort_limit, dtype=float))
        self.pipe_radius = np.array([rack.support.radius, rack.inspected.radius])
        self.eye = np.eye(robot.n)
        self.zero = np.zeros(robot.n)
        # Fixed data of the step, built once: the pipe centres and gravity in W, the mask of B's upper triangle
        # (Pinocchio's CRBA defines the upper triangle only) and LAPACK's Cholesky routines, called
        # directly (scipy's cho_factor/cho_solve run the same ones behind input checks).
        self.pipe_centers = np.array([[0.0, *rack.support.center], [0.0, *rack.inspected.center]])
        self.gravity_w = np.array([0.0, 0.0, -GRAVITY])
        self.upper = np.triu(np.ones((robot.n, robot.n), dtype=bool))
        self.potrf, self.potrs = get_lapack_funcs(('potrf', 'potrs'), (self.eye,))

    def set_posture_reference(self, posture: ArmReference | None) -> None:
        """The whole-arm reference q_ref(t) of the posture task (None: damping of the self-motion only).

        Set once, before the run: it is part of the controller's fixed data, like the gains.
        """
        if posture is not None and posture.q.shape[1] != self.robot.n:
            raise ValueError(f'posture reference has {posture.q.shape[1]} joints, the arm {self.robot.n}')
        stab = self.params.stabilization
        if posture is not None and stab.enabled and min(stab.k_r, stab.k_d) <= 0.0:
            raise ValueError(f'a posture reference with the rover task needs k_r, k_d > 0, got {stab.k_r}, {stab.k_d}')
        # With a reference that keeps d_safe by construction, eq. (16) is the safety net below it only:
        # at its paper d_start (0.164 m) it pushes the coil away from q_ref through most of the gap.
        self.avoidance_params = (self.params.avoidance if posture is None else dataclasses.replace(
            self.params.avoidance, d_start=self.params.posture_avoidance_start))
        self.posture = posture

    LIVE_FIELDS = frozenset({'k_p', 'k_d', 'k_pf', 'k_if', 'posture_k_p', 'null_damping', 'friction_compensation'})

    def retune(self, params: HybridParams) -> None:
        """New gains from the next step on (the live parameters, piperack.core.parameters).

        Only :data:`LIVE_FIELDS` may differ: the avoidance skeleton, the torque limits and the rover
        task are built with the controller.  The force integral (:class:`HybridState`) carries over,
        so the commanded force does not step.
        """
        if dataclasses.replace(params, **{f: getattr(self.params, f) for f in self.LIVE_FIELDS}) != self.params:
            raise ValueError(f'only {", ".join(sorted(self.LIVE_FIELDS))} may change while the controller runs')
        params.validate()
        self.params = params

    def _relative_to_posture(self, request: StabilizationRequest, t: float, am: ArmMoment, pipe_center: np.ndarray,
                             offset: float) -> StabilizationRequest:
        """The rover task around the posture reference, as the request M'* of the priority-2 task.

        The task is unchanged, sigma'' = -k_d (sigma' - k_r M'*) (docs/ARM_REFERENCE.md):

            sigma'' = sigma''_ref + K_Ps (sigma_ref + offset - sigma) + K_Ds (sigma'_ref + k_r M* - sigma'),

        sigma_ref = sigma(q_ref), offset = int k_r M* dt.  Why: the planned motion's own weight shift
        is no disturbance for the task to damp, and sigma cannot drift off sigma_ref through the
        posture task, which lies below it; the MPC's request keeps its meaning (a rate of sigma).
        """
        stab, p = self.params.stabilization, self.params
        if self.posture is None:
            raise RuntimeError('the weight-shift task follows the posture reference: set it first')
        c, dc, ddc = self.posture.com_sample(t)
        G = self.robot.arm_mass * self.arm.gravity.linear
        r = c - pipe_center
        sigma_ref = float(r[1] * G[2] - r[2] * G[1])
        rate_ref = float(dc[1] * G[2] - dc[2] * G[1])
        acc = (float(ddc[1] * G[2] - ddc[2] * G[1]) + p.moment_k_p * (sigma_ref + offset - am.sigma)
               + p.moment_k_d * (rate_ref + stab.k_r * request.moment - am.sigma_dot))
        return dataclasses.replace(request, moment=(acc / stab.k_d + am.sigma_dot) / stab.k_r)

    def pipes_in_rover_frame(self, roll: float) -> np.ndarray:
        """(2, 3) centres of the [support, inspected] pipe axes in S (any point on the axis, x = 0)."""
        return self._pipes_in(rover_pose(self.rover, self.rack, roll))

    def _barrier_rows(self, av: AvoidanceResult, dq: np.ndarray, roll: float, roll_rate: float) -> BarrierRows:
        """The d0 barrier's rows (:mod:`clearance_barrier`) below its watch distance, from eq. (16)'s geometry."""
        p = self.params
        near = pipe_rows_below(self.data, av.geometry, self.skeleton, p.barrier.watch_distance)
        return barrier_rows(near, dq, self._pipe_velocity(roll, roll_rate), self.avoidance_params.d0 + p.barrier.margin,
                            p.barrier)

    def _pipe_velocity(self, roll: float, roll_rate: float) -> np.ndarray:
        """The (2, 2) y-z velocity in S of the [support, inspected] pipe axes as the rover rolls [m/s].

        A central difference of their place in S over the roll.
        """
        eps = 1.0e-6
        ahead = self._pipes_in(rover_pose(self.rover, self.rack, roll + eps))
        behind = self._pipes_in(rover_pose(self.rover, self.rack, roll - eps))
        return (ahead - behind)[:, 1:] * (roll_rate / (2.0 * eps))

    def _pipes_in(self, T_ws: pin.SE3) -> np.ndarray:
        """The pipe centres in S for the rover pose T_W_S: R^T (c - p)."""
        return (self.pipe_centers - T_ws.translation) @ T_ws.rotation

    @staticmethod
    def _reference_in(ref: TrajectorySample, T_ws: pin.SE3, roll_rate: float, pipe_center: np.ndarray
                      ) -> TrajectorySample:
        if ref.frame == 'rover':
            return ref
        if ref.frame != 'world':
            raise ValueError(f"reference frame must be 'world' or 'rover', got {ref.frame!r}")
        rel = ref.in_frame(T_ws.inverse(), 'rover')
        w_s = np.array([roll_rate, 0.0, 0.0])
        tw = rel.twist.copy()
        tw[:3] -= pin.skew(w_s) @ (rel.pose.translation - pipe_center)
        tw[3:] -= w_s
        return TrajectorySample(rel.t, rel.pose, tw, rel.acceleration, 'rover')

    def step(self, state: HybridState, q: np.ndarray, dq: np.ndarray, roll: float, roll_rate: float,
             reference: TrajectorySample, f_des: float, request: StabilizationRequest,
             wrench: np.ndarray) -> HybridOutput:
        """One control step.

        ``f_des``: pressing force wanted along the probe's z [N] (>= 0); ``wrench``: (6,) wrench the pipe
        exerts on the probe, in B, [f; m] (the /probe/wrench topic).
        """
        p, arm, data = self.params, self.arm, self.data
        ee = self.robot.ee_frame
        roll = self.filtered_roll(state, roll, roll_rate)
        T_ws = rover_pose(self.rover, self.rack, roll)
        arm.gravity.linear = T_ws.rotation.T @ self.gravity_w      # g_S of this roll, in the private copy
        pipes = self._pipes_in(T_ws)

        # Kinematics: J' q' from the frame acceleration at q'' = 0 (before RNEA overwrites data.a).
        pin.forwardKinematics(arm, data, q, dq, self.zero)
        pin.computeJointJacobians(arm, data)                       # of the placements just computed
        pin.updateFramePlacements(arm, data)
        Jdot_dq = pin.getFrameAcceleration(arm, data, ee, pin.LOCAL).vector
        J = pin.getFrameJacobian(arm, data, ee, pin.LOCAL)
        T_b = data.oMf[ee]
        tip = T_b.translation.copy()

        # Dynamics of eq. (3); B^-1 by Cholesky (B from its upper triangle, symmetric).
        B = pin.crba(arm, data, q)
        B = np.where(self.upper, B, B.T)
        c, info = self.potrf(B, lower=False, clean=False)
        if info == 0:
            B_inv, info = self.potrs(c, self.eye, lower=False)
        if info != 0:
            raise np.linalg.LinAlgError(f'joint-space inertia not positive definite (LAPACK info {info})')
        h = pin.nonLinearEffects(arm, data, q, dq)

        # (11): lambda from the tip's distance to the inspected pipe surface, or 1 while the measured
        # pressing force holds the contact latch.
        rel = tip[1:] - pipes[1, 1:]
        surface = float(math.hypot(rel[0], rel[1]) - self.pipe_radius[1])
        f_meas = -float(wrench[FORCE_AXIS])
        contact = p.contact_force_on > 0.0 and (
            f_meas >= p.contact_force_on or (state.contact and f_meas > p.contact_force_off))
        lam_step = 1.0 if contact else cosine_step(surface, p.lambda_d_contact, p.lambda_d_free)
        lam = state.lam + p.lambda_filter * (lam_step - state.lam)
        stab_p = p.stabilization
        f_assist = 0.0
        if stab_p.enabled and stab_p.contact_assist and contact and f_des > 0.0:
            lever = pressing_lever(tip, T_b.rotation[:, FORCE_AXIS], pipes[0])
            f_assist = contact_force_change(request.moment, lever, f_des, stab_p)
            # the weight-shift task gets only what the pressing force does not deliver
            request = dataclasses.replace(request, moment=request.moment - lever * f_assist)
        f_cmd = f_des + f_assist

        # (13): motion control in B.
        task = damped_task_inverse(J, B_inv, p.singular_threshold, p.max_damping)
        ref = self._reference_in(reference, T_ws, roll_rate, pipes[0])
        V_b = J @ dq
        X = T_b.actInv(ref.pose)
        err = pin.log6(X).vector
        R_d = ref.pose.rotation
        v_d, w_d = ref.twist[:3], ref.twist[3:]
        # Rows [v_d; w_d; v'_d - w_d x v_d; w'_d] rotated into B at once: V_d and V'_d of B.
        W = np.empty((4, 3))
        W[:2] = ref.twist.reshape(2, 3)
        W[2] = ref.acceleration[:3] - pin.skew(w_d) @ v_d
        W[3] = ref.acceleration[3:]
        V_d, dV_d = (W @ R_d).reshape(2, 6)
        Ad = X.action
        V_ref = Ad @ V_d
        dV_ref = Ad @ dV_d - (pin.Motion(V_b).cross(pin.Motion(V_ref))).vector
        a_task = dV_ref + p.k_d * (V_ref - V_b) + p.k_p * err
        a_task[FORCE_AXIS] *= 1.0 - lam                                    # P of eq. (11), diagonal
        u_v = task.pinv @ (a_task - Jdot_dq)

        # (15), (17): priority 2 (rover stabilisation), priority 3 (avoidance + self-motion damping).
        active = ['motion']
        ddq = u_v.copy()
        moment_pred, sigma, scale = float('nan'), float('nan'), 0.0
        if self.posture is not None:
            q_ref, dq_ref = self.posture.sample(reference.t)
        offset = state.moment_offset
        if p.stabilization.enabled:
            am = arm_moment(arm, data, q, dq, pipes[0])
            if self.posture is not None:
                offset += p.stabilization.k_r * request.moment * p.period
                request = self._relative_to_posture(request, reference.t, am, pipes[0], state.moment_offset)
            N1 = null_space_projector(J, task.pinv)
            stab = stabilization_acceleration(am, request, p.stabilization, u_v, N1, B_inv)
            ddq += stab.ddq
            sigma, scale = am.sigma, stab.scale
            active.append('stabilization')
        av: AvoidanceResult = avoidance_torques(data, tip, self.skeleton, pipes[:, 1:], self.pipe_radius,
                                                B_inv, self.avoidance_params)
        if av.active_pipe or av.active_self:
            active.append('avoidance')
        u_av = B_inv @ av.tau
        peak = float(np.abs(u_av).max())
        if peak > p.max_avoidance_acceleration:
            u_av *= p.max_avoidance_acceleration / peak
        if self.posture is not None:
            u_av += p.posture_k_p * (q_ref - q) + p.null_damping * (dq_ref - dq)
            active.append('posture')
        else:
            u_av -= p.null_damping * dq
        if p.stabilization.enabled:
            J_aug = augmented_jacobian(J, am.J_sigma[None, :])
            aug = damped_task_inverse(J_aug, B_inv, p.singular_threshold, p.max_damping)
        else:   # J_aug = J: the E-E task's inverse is the augmented one
            J_aug, aug = J, task
        ddq += u_av - aug.pinv @ (J_aug @ u_av)                            # N_aug u_av, N_aug = I - J_aug# J_aug
        if p.stabilization.enabled:
            moment_pred = am.sigma + am.reaction(ddq)

        # (14) with (12): tau = tau_fm + tau_fc.
        e_f = f_cmd - f_meas
        # The integral runs only in full contact mode (lambda = 1): during the approach the force error is
        # the whole reference and would wind up before the probe touches.
        integral = state.force_integral + (e_f * p.period if lam >= 1.0 else 0.0)
        binding = 0
        rows = (self._barrier_rows(av, dq, roll, roll_rate)
                if p.barrier.enabled and av.min_pipe_distance < p.barrier.watch_distance else None)
        if rows is not None and violated(rows, ddq):
            # q'' the closest to the nominal in the inverse inertia metric, without the torques added after
            # (14)'s B q'' + h: the force task's balance the contact, the friction feed-forward the joints'
            # friction.  While pressing (lambda > 0) in the null space of the E-E and rover tasks: the metric
            # B^-1 - J_aug# J_aug B^-1 leaves their accelerations, and so the probe's contact, as eq. (17)
            # has them.
            metric = B_inv - aug.pinv @ (J_aug @ B_inv) if lam > 0.0 else B_inv
            ddq, binding = barrier_filter(ddq, metric, rows, p.max_avoidance_acceleration)
            if binding > 0:
                active.append('barrier')
                if p.stabilization.enabled:
                    moment_pred = am.sigma + am.reaction(ddq)
        tau = B @ ddq + h
        if lam > 0.0:
            active.append('force')
            a_f = p.k_pf * e_f + p.k_if * integral
            tau += lam * (J[FORCE_AXIS] * f_cmd + (task.Lambda[:, FORCE_AXIS] @ J) * a_f)
        if self.posture is not None and p.friction_compensation > 0.0:
            # Coulomb joint friction fed forward in the direction of the reference's motion: the light
            # distal modules need ~1e-3 N m to follow, well below a friction of 0.05 N m.  While the
            # barrier binds, along the motion it commands instead: the reference's leads into the pipe,
            # and the barrier's change of torque on those modules is far below the friction.
            motion = dq + p.period * ddq if binding > 0 else dq_ref
            tau += p.friction_compensation * np.tanh(motion / p.friction_velocity)
        saturated = bool((np.abs(tau) > self.limit).any())
        tau = np.minimum(np.maximum(tau, -self.limit), self.limit)
        if lam <= 0.0:
            integral = 0.0
        elif saturated:
            integral = state.force_integral

        rot = pin.log3(T_b.rotation.T @ R_d)
        pos = ref.pose.translation - tip
        diag = Diagnostics(
            lam=lam, surface_distance=surface, roll=roll, f_des=f_des, f_meas=f_meas,
            ee_pos_err=math.sqrt(pos @ pos), ee_rot_err=math.sqrt(rot @ rot),
            cond_J=task.condition, damping=task.damping, min_obstacle_distance=av.min_pipe_distance,
            min_self_distance=av.min_self_distance, saturated=saturated, active_tasks=tuple(active),
            arm_moment=moment_pred, static_moment=sigma, stabilization_scale=scale,
            f_assist=f_assist, barrier_rows=binding)
        return HybridOutput(tau, HybridState(integral, lam, offset, contact, roll, roll_rate), diag, ddq)

    def filtered_roll(self, state: HybridState, roll: float, roll_rate: float) -> float:
        """Complementary filter of the roll.

        The prediction from the previous estimate and the measured rate (trapezoidal), corrected toward
        the measured roll with gain c = ``roll_filter``:

            roll_pred = roll_f,k-1 + Ts (rate_k-1 + rate_k) / 2,  roll_f,k = roll_pred + c (roll_k - roll_pred).

        The rate carries the motion without lag; the roll's white noise is attenuated to
        sqrt(c / (2 - c)) of its sigma (0.16 at c = 0.05).  c = 1 (or no estimate yet) is the raw roll.
        """
        c = self.params.roll_filter
        if c >= 1.0 or not math.isfinite(state.roll):
            return roll
        pred = state.roll + 0.5 * self.params.period * (state.roll_rate + roll_rate)
        return pred + c * (roll - pred)
