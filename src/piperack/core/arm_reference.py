"""Whole-arm reference for a planned E-E motion: q_ref(t), q'_ref(t) by sequential differential IK.

The planner (Sec. 5) gives only the probe's pose; the 21-joint arm's 15 redundant degrees of freedom are
left to the controller's null space (Sec. 7), where the E-E task alone lets the coil fold into itself
and the body cross the pipes on the way through the gap (docs/ARM_REFERENCE.md).  This module computes,
offline and once, a joint trajectory that follows the plan AND keeps the body clear, so that the
controller can track it as its lowest-priority posture task (hybrid_control, eq. (17)).

On every control tick t_k = t_0 + k Ts (k = 0 .. N) the joint velocity x = q'_k is the solution of the
quadratic program (solved with OSQP)

    min_x  ||W (J_b x - V_k)||^2 + w_v ||x||^2 + w_s ||x - q'_(k-1)||^2
    s.t.   max(-v_max, (q_min - q_k) / Ts) <= x <= min(v_max, (q_max - q_k) / Ts)      (joint limits)
           d_i(q_k) + grad d_i(q_k) . x Ts >= d_safe                (every link-pipe and link-link pair)

and q_(k+1) = q_k + Ts x.  J_b is the body Jacobian of the probe tip in B, V_k = log6(T_b(q_k)^-1
T_d(t_(k+1))) / Ts the body twist that reaches the next planned pose in one tick (first order: the
pose error does not accumulate), W = diag(1, 1, 1, rho, rho, rho) [1, m] weighs rotation against
translation.  d_i are the capsule-skeleton clearances of piperack.core.avoidance (the same links,
radii and pairs as eq. (16)), linearised; a row is bounded only while d_i < d_activation.  The plan
is infeasible for this arm when, at some tick, the pose of the result is farther than the tolerance from
the planned one, or when the constraints cannot all hold: :class:`ArmReferenceError` names the time,
the error and the binding constraints.

Contact stage (optional, ``contact_s`` > 0): after the plan's end the ticks continue while the target
moves the probe along its z axis onto the inspected pipe's surface (:class:`ContactApproach`), where
the force controller takes it, so that q_ref is the body's configuration in contact too; there the
link - inspected pipe rows are bounded by ``contact_safe_distance``.

Everything is in the arm model's frame S with the rover at the placement T_W_S the plan assumes (fixed,
or :func:`balanced_rover`).  Units: m, s, rad.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Protocol, Union

import numpy as np
import osqp
import pinocchio as pin
from scipy import sparse

from piperack.core import geometry
from piperack.core.arm_params import ArmReferenceParams
from piperack.core.avoidance import AvoidanceParams, Skeleton, build_skeleton, clearances
from piperack.core.config import InfeasibleError
from piperack.core.model import ModelData, RobotModel, create_data, ee_pose, robot_com, rover_rotation
from piperack.core.params import PipeParams, RackParams, RoverParams
from piperack.core.time_law import quintic
from piperack.core.trajectory import TrajectorySample

PIPE_NAMES = ('support_pipe', 'inspected_pipe')


@dataclass(frozen=True)
class Binding:
    """A constraint that binds the whole-arm reference: a limit of a joint, or a clearance of a pair.

    ``kind``: 'position', 'velocity' or 'acceleration' (of ``joint``, its ``upper`` or lower bound),
    'clearance' (of ``pair``, ``(link, link or pipe)``), or 'joint' (a joint's row of the IK, before
    it is known which of its bounds binds).
    """

    kind: str
    joint: str = ''
    upper: bool = False
    pair: tuple[str, str] = ('', '')

    def __str__(self) -> str:
        if self.kind == 'clearance':
            return f'clearance {self.pair[0]} - {self.pair[1]}'
        if self.kind == 'joint':
            return self.joint
        return f'{self.kind} limit of {self.joint} ({"upper" if self.upper else "lower"})'


class ArmReferenceError(InfeasibleError):
    """The plan cannot be followed by the arm within its limits and clearances.

    ``binding``: the constraints that bound it where it failed (what would free it), as data.
    """

    def __init__(self, message: str, binding: tuple[Binding, ...] = ()) -> None:
        super().__init__(message)
        self.binding = binding


class PoseSampler(Protocol):
    """A motion of the probe tip that can be sampled in time (a plan, or a plan and its contact stage)."""

    def sample(self, t: float) -> TrajectorySample:
        """The E-E sample at time ``t`` [s]."""


# T_W_S for the arm at q at time t [s]
RoverPlacement = Callable[[float, np.ndarray], pin.SE3]


def balanced_rover(robot: RobotModel, rover: RoverParams, rack: RackParams, initial_theta: float,
                   settle_s: float, t0: float = 0.0, theta_ref: float = 0.0) -> RoverPlacement:
    """Where the MPC holds the rover while the arm moves, as a rover placement (t, q) -> T_W_S.

    Standing on the support pipe, rolled so that the whole-robot CoM angle (with the arm at q) is
    theta_nom(t) = theta_0 + (theta_ref - theta_0) s((t - t0) / settle_s), s the quintic rest-to-rest
    profile: from the start angle to the MPC's setpoint in ``settle_s`` [s], then held there as the arm's
    CoM moves (the rover rolls with it).
    """
    data = create_data(robot)

    def placement(t: float, q: np.ndarray) -> pin.SE3:
        tau = (t - t0) / settle_s if settle_s > 0.0 else 1.0
        theta = initial_theta + (theta_ref - initial_theta) * quintic(min(max(tau, 0.0), 1.0))[0]
        roll = geometry.roll_for_theta(rover, rack.support, robot_com(robot, data, q), theta)
        y, z = geometry.standing_pose(rover, rack.support, roll)
        return pin.SE3(rover_rotation(roll), np.array([0.0, y, z]))
    return placement


def contact_travel(pose: pin.SE3, pipe: PipeParams) -> float:
    """Distance [m] from the probe tip to a pipe's surface along the probe's z axis.

    Along the probing direction from the tip at ``pose`` (in W) to the surface of ``pipe`` (a cylinder
    along x): the first s >= 0 with |(p + s z)_yz - c| = R.
    """
    p = pose.translation[1:] - np.asarray(pipe.center, dtype=float)
    u = pose.rotation[1:, 2]
    a, b, c = float(u @ u), float(p @ u), float(p @ p) - pipe.radius ** 2
    disc = b * b - a * c
    if a < 1e-12 or disc < 0.0 or -b - math.sqrt(max(disc, 0.0)) < 0.0:
        raise ArmReferenceError(f'contact stage: the probe axis at the end of the plan '
                                f'(tip y={pose.translation[1]:.4f}, z={pose.translation[2]:.4f} m) does not point at '
                                'the inspected pipe from outside')
    return (-b - math.sqrt(disc)) / a


@dataclass(frozen=True)
class ContactApproach:
    """The plan, followed by its contact stage.

    After the plan's end t_e the final pose moves along its own z axis (the probing direction) by
    ``travel`` s((t - t_e) / ``duration``), s the quintic rest-to-rest profile, so that the tip ends on
    the inspected pipe's surface (``contact_travel``).  This is where the force controller takes the
    probe (eq. (12)), so the whole-arm reference plans the body for it.  In the plan's frame (W); units
    m, s.
    """

    plan: PoseSampler
    end_time: float
    travel: float
    duration: float

    def sample(self, t: float) -> TrajectorySample:
        """The plan up to its end, then the approach along the final pose's z axis."""
        if t <= self.end_time:
            return self.plan.sample(t)
        end = self.plan.sample(self.end_time)
        s, ds, dds = quintic((t - self.end_time) / self.duration)
        z = end.pose.rotation[:, 2] * self.travel
        zero = np.zeros(3)
        return TrajectorySample(t, pin.SE3(end.pose.rotation, end.pose.translation + s * z),
                                np.concatenate([ds / self.duration * z, zero]),
                                np.concatenate([dds / self.duration ** 2 * z, zero]), end.frame)


@dataclass(frozen=True)
class ArmReference:
    """The whole-arm reference: q_ref and q'_ref on the ticks t_0 + k Ts, k = 0 .. N.

    q' of tick k holds until tick k + 1 (so q_ref is piecewise linear and exact between ticks), q'_N = 0
    (the end of the plan is a rest).
    """

    t0: float
    period: float
    q: np.ndarray                 # (N + 1, n) [rad]
    dq: np.ndarray                # (N + 1, n) [rad/s]
    rover_pose: pin.SE3           # T_W_S at the start (fixed, or the first of the placement's)
    ee_position: np.ndarray       # (N + 1, 3) p(q_k) in S [m]
    ee_rotation: np.ndarray       # (N + 1, 3, 3) R(q_k) in S
    ee_twist: np.ndarray          # (N + 1, 6) [v; w] = J(q_k) q'_k in S (local-world-aligned)
    com: np.ndarray               # (N + 1, 3) arm CoM c(q_k) in S [m]
    com_rate: np.ndarray          # (N + 1, 3) J_c(q_k) q'_k in S [m/s]
    world_position: np.ndarray    # (N + 1, 3) T_W_S,k p(q_k): the E-E in W with the assumed placement [m]
    world_rotation: np.ndarray    # (N + 1, 3, 3)
    world_twist: np.ndarray       # (N + 1, 6) [v; w] in W from tick k to k + 1 (the placement's roll included)
    world_from: float             # ee_sample is in W from this time on, in S before [s]
    contact_from: float           # end of the plan: ee_sample holds the E-E of this tick from then on [s]
    contact_travel: float         # probe motion along its z in the contact stage after it (0: none) [m]
    min_pipe_distance: float      # over all ticks, true (not linearised) clearances [m]
    min_self_distance: float
    final_position_error: float   # |p(q) - p_plan| at the end of the plan (contact_from) [m]
    final_orientation_error: float  # [rad]
    max_position_error: float     # over all ticks [m]
    max_orientation_error: float  # [rad]

    @property
    def end_time(self) -> float:
        """Time of the last tick [s]."""
        return self.t0 + (len(self.q) - 1) * self.period

    def _tick(self, t: float) -> int:
        return int(min(max(math.floor((t - self.t0) / self.period + 1e-6), 0), len(self.q) - 1))

    def ee_sample(self, t: float) -> TrajectorySample:
        """The E-E motion of q_ref at the tick at or before t.

        Pose, twist and the twist's forward difference.  Before ``world_from`` in the rover frame S (J
        q'_ref), so that the arm executes q_ref relative to the rover whatever the rover does (the MPC's
        fast initial roll); from then on in W with the assumed rover placement, so that the probe holds
        the plan (within the tolerances, exactly at the end) against the rover's roll, as the contact
        with the pipe needs.  From ``contact_from`` on, the pose of that tick at rest: in the contact
        stage only the posture follows the probe onto the pipe; along its z the force controller moves it
        (eq. (11)-(12)).
        """
        hold = self._tick(self.contact_from)
        k = min(self._tick(t), hold)
        world = t >= self.world_from
        p, R, tw = ((self.world_position, self.world_rotation, self.world_twist) if world
                    else (self.ee_position, self.ee_rotation, self.ee_twist))
        frame = 'world' if world else 'rover'
        if t < self.t0 or k == hold:
            zero = np.zeros(6)
            return TrajectorySample(t, pin.SE3(R[k], p[k]), zero, zero, frame)
        return TrajectorySample(t, pin.SE3(R[k], p[k]), tw[k].copy(), (tw[k + 1] - tw[k]) / self.period, frame)

    def com_sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c_ref, c'_ref, c''_ref) in S at the tick at or before t.

        The arm CoM of q_ref, its rate and the rate's forward difference.
        """
        k = self._tick(t)
        if t < self.t0 or k == len(self.q) - 1:
            return self.com[k].copy(), np.zeros(3), np.zeros(3)
        return self.com[k].copy(), self.com_rate[k].copy(), (self.com_rate[k + 1] - self.com_rate[k]) / self.period

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref(t), q'_ref(t)).

        Before t_0 the first configuration and after the end the last one, both at rest.
        """
        if t <= self.t0:
            return self.q[0].copy(), np.zeros(self.q.shape[1])
        k = int(math.floor((t - self.t0) / self.period + 1e-6))
        if k >= len(self.q) - 1:
            return self.q[-1].copy(), np.zeros(self.q.shape[1])
        return self.q[k] + (t - self.t0 - k * self.period) * self.dq[k], self.dq[k].copy()


def _dense_csc(M: np.ndarray) -> sparse.csc_matrix:
    """Every entry stored (zeros included), so OSQP's sparsity pattern stays fixed under updates."""
    m, n = M.shape
    return sparse.csc_matrix((M.flatten(order='F'), np.tile(np.arange(m), n), np.arange(0, m * n + 1, m)),
                             shape=(m, n))


def _upper_pattern(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the upper triangle of an n x n matrix in CSC order (column by column)."""
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))
    return rows[order], cols[order]


def _upper_csc(M: np.ndarray, pattern: tuple[np.ndarray, np.ndarray]) -> sparse.csc_matrix:
    rows, cols = pattern
    n = M.shape[0]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=n))])
    return sparse.csc_matrix((M[pattern], rows, indptr), shape=(n, n))


class _Kinematics:
    """Placements, the E-E body Jacobian and the clearances of one configuration."""

    def __init__(self, robot: RobotModel, skeleton: Skeleton, pipes_yz: np.ndarray, pipe_radius: np.ndarray):
        self.robot, self.arm, self.data = robot, robot.arm, robot.arm.createData()
        self.skeleton, self.pipes_yz, self.pipe_radius = skeleton, pipes_yz, pipe_radius

    def at(self, q: np.ndarray):
        pin.computeJointJacobians(self.arm, self.data, q)
        pin.updateFramePlacements(self.arm, self.data)
        ee = self.robot.ee_frame
        T = self.data.oMf[ee].copy()
        J = pin.getFrameJacobian(self.arm, self.data, ee, pin.LOCAL)
        c = clearances(self.data, T.translation, self.skeleton, self.pipes_yz, self.pipe_radius)
        return T, J, c


def _pose_error(T: pin.SE3, T_d: pin.SE3) -> tuple[float, float]:
    return (float(np.linalg.norm(T_d.translation - T.translation)),
            float(np.linalg.norm(pin.log3(T.rotation.T @ T_d.rotation))))


def constraint_rows(robot: RobotModel, skeleton: Skeleton) -> list[Binding]:
    """The QP's rows: joints, then link-pipe pairs (segment-major), then link-link pairs."""
    links = [f'arm_link_{j}' for j in skeleton.seg_joint]
    rows = [Binding('joint', joint=name) for name in robot.joint_names]
    rows += [Binding('clearance', pair=(links[s], PIPE_NAMES[k])) for s in range(len(links)) for k in range(2)]
    rows += [Binding('clearance', pair=(links[a], links[b])) for a, b in zip(skeleton.pair_a, skeleton.pair_b)]
    return rows


def _joint_box(q: np.ndarray, dq_prev: np.ndarray, q_lo: np.ndarray, q_hi: np.ndarray, v_max: np.ndarray,
               a_max: float, dt: float) -> np.ndarray:
    """(2, n) bounds on q'_k.

    Speed limit; position limits, braking at a_max in time (v <= sqrt(2 a_max (q_max - q))); acceleration
    limit where it is compatible with those (the limits win where not).
    """
    room_hi, room_lo = np.maximum(q_hi - q, 0.0), np.maximum(q - q_lo, 0.0)
    hi = np.minimum(v_max, np.minimum(room_hi / dt, np.sqrt(2.0 * a_max * room_hi)))
    lo = -np.minimum(v_max, np.minimum(room_lo / dt, np.sqrt(2.0 * a_max * room_lo)))
    acc_lo, acc_hi = np.maximum(lo, dq_prev - a_max * dt), np.minimum(hi, dq_prev + a_max * dt)
    ok = acc_lo <= acc_hi
    return np.array([np.where(ok, acc_lo, lo), np.where(ok, acc_hi, hi)])


def _binding(row: Binding, index: int, upper: bool, v_max: np.ndarray, dq_prev: np.ndarray, a_max: float,
             x: float, dt: float) -> Binding:
    """What a binding row is: a clearance, or which of a joint's speed, acceleration or position bounds."""
    if index >= len(v_max):
        return row
    if abs(abs(x) - v_max[index]) < 1e-6:
        kind = 'velocity'
    elif math.isfinite(a_max) and abs(abs(x - dq_prev[index]) - a_max * dt) < 1e-6:
        kind = 'acceleration'
    else:
        kind = 'position'
    return Binding(kind, joint=row.joint, upper=upper)


def build_arm_reference(robot: RobotModel, rack: RackParams, rover_pose: Union[pin.SE3, RoverPlacement],
                        plan: PoseSampler, start_time: float, end_time: float, q0: np.ndarray,
                        params: ArmReferenceParams = ArmReferenceParams(),
                        avoidance: AvoidanceParams = AvoidanceParams(), world_after: float = 0.0) -> ArmReference:
    """The whole-arm reference q_ref, q'_ref that executes ``plan``.

    On the ticks from ``start_time`` to ``end_time`` [s] (``plan``: samples in 'world', or in 'rover'),
    starting at ``q0`` (see the module docstring), with the rover at ``rover_pose`` = T_W_S: fixed, or a
    placement (t, q) -> T_W_S such as :func:`balanced_rover` (evaluated at q_k for tick k: quasi-static,
    the roll's dependence on q is not in the gradients).  Deterministic.  Raises ArmReferenceError naming
    the time, the error and the binding constraints if the plan cannot be followed, or if q0 starts
    inside a clearance.  ``ee_sample`` is in W from ``start_time + world_after`` on (see
    :meth:`ArmReference.ee_sample`).  With ``params.contact_s`` > 0 (a plan in W) the ticks continue
    after ``end_time`` through the contact stage (:class:`ContactApproach`), where the link - inspected
    pipe rows keep ``params.contact_safe_distance`` instead of ``safe_distance``.
    """
    params.validate()
    n, dt = robot.n, params.period
    plan_steps = int(math.ceil((end_time - start_time) / dt - 1e-9))
    target, travel, steps = plan, 0.0, plan_steps
    if params.contact_s > 0.0:
        end = plan.sample(end_time)
        if end.frame != 'world':
            raise ValueError(f"the contact stage needs a plan in W, got frame '{end.frame}'")
        if params.contact_safe_distance < avoidance.d0:
            raise ValueError(f'contact_safe_distance {params.contact_safe_distance} m is below d0 = {avoidance.d0} m')
        travel = contact_travel(end.pose, rack.inspected)
        target = ContactApproach(plan, end_time, travel, params.contact_s)
        steps = int(math.ceil((end_time + params.contact_s - start_time) / dt - 1e-9))
    skeleton = build_skeleton(robot.arm, avoidance)
    placement = rover_pose if callable(rover_pose) else (lambda t, q: rover_pose)
    kin = _Kinematics(robot, skeleton, np.zeros((2, 2)), np.array([rack.support.radius, rack.inspected.radius]))
    names = constraint_rows(robot, skeleton)
    v_max = (np.full(n, params.velocity_limit) if params.velocity_limit > 0.0
             else np.array(robot.velocity_limit, dtype=float))
    q_lo, q_hi = robot.lower + params.limit_margin, robot.upper - params.limit_margin
    W = np.diag([1.0, 1.0, 1.0, params.rotation_weight, params.rotation_weight, params.rotation_weight])
    reg = (params.velocity_weight + params.smoothness_weight) * np.eye(n)
    mid, half = 0.5 * (robot.upper + robot.lower), 0.5 * (robot.upper - robot.lower)

    def in_s(t: float, T_sw: pin.SE3) -> pin.SE3:
        s = target.sample(t)
        return s.pose if s.frame == 'rover' else T_sw * s.pose

    def place(t: float, q: np.ndarray) -> tuple[pin.SE3, pin.SE3]:
        T_ws = placement(t, q)
        T_sw = T_ws.inverse()
        kin.pipes_yz = np.array([T_sw.act(np.array([0.0, *p.center]))[1:] for p in (rack.support, rack.inspected)])
        return T_ws, T_sw

    inspected_rows = np.arange(1, 2 * len(skeleton.seg_joint), 2)   # in d: pipe rows (segment-major), then self
    q = np.asarray(q0, dtype=float).copy()
    qs, dqs = np.empty((steps + 1, n)), np.zeros((steps + 1, n))
    ee_p, ee_R, ee_v = np.empty((steps + 1, 3)), np.empty((steps + 1, 3, 3)), np.zeros((steps + 1, 6))
    w_p, w_R, w_v = np.empty((steps + 1, 3)), np.empty((steps + 1, 3, 3)), np.zeros((steps + 1, 6))
    com, com_rate = np.empty((steps + 1, 3)), np.zeros((steps + 1, 3))
    dq_prev = np.zeros(n)
    solver = None
    upper = _upper_pattern(n)   # P's stored entries: OSQP takes the upper triangle
    min_pipe = min_self = math.inf
    worst_p = worst_r = 0.0
    binding: list[Binding] = []
    for k in range(steps + 1):
        t = start_time + k * dt
        T_ws, T_sw = place(t, q)
        if k == 0:
            T_ws0 = T_ws.copy()
        T, J, c = kin.at(q)
        d = np.concatenate([c.pipe_distance.ravel(), c.self_distance])
        grads = np.vstack([c.pipe_gradient.reshape(-1, n), c.self_gradient])
        min_pipe = min(min_pipe, float(np.min(c.pipe_distance)))
        min_self = min(min_self, float(np.min(c.self_distance)))
        if np.min(d) < avoidance.d0:
            i = int(np.argmin(d))
            raise ArmReferenceError(f't = {t:.3f} s: {names[n + i]} is {d[i]:.4f} m, below d0 = '
                                    f'{avoidance.d0} m' + (' at the initial configuration' if k == 0 else ''),
                                    (names[n + i],))
        e_p, e_r = _pose_error(T, in_s(t, T_sw))
        worst_p, worst_r = max(worst_p, e_p), max(worst_r, e_r)
        if e_p > params.position_tolerance or e_r > params.orientation_tolerance:
            raise ArmReferenceError(
                f't = {t:.3f} s: the arm cannot follow the plan: E-E error {e_p:.4f} m / {e_r:.4f} rad '
                f'(tolerance {params.position_tolerance} m / {params.orientation_tolerance} rad); binding at '
                f'{t - dt:.3f} s: {", ".join(map(str, binding)) or "none (kinematic limit of the arm)"}',
                tuple(binding))
        qs[k] = q
        ee_p[k], ee_R[k] = T.translation, T.rotation
        T_w = T_ws * T
        w_p[k], w_R[k] = T_w.translation, T_w.rotation
        J_c = pin.jacobianCenterOfMass(robot.arm, kin.data, q, False)
        com[k] = kin.data.com[0]
        if k == steps:
            break
        V = pin.log6(T.actInv(in_s(t + dt, T_sw))).vector / dt
        WJ = W @ J
        # joint-limit avoidance: inside the outer band of a joint's range, ask for an inward speed
        reach = (np.abs(q - mid) / half - (1.0 - params.limit_band)) / params.limit_band
        w_lim = params.limit_weight * np.clip(reach, 0.0, 1.0) ** 2
        v_in = params.limit_speed * np.sign(mid - q)
        P = 2.0 * (WJ.T @ WJ + reg + np.diag(w_lim))
        g = -2.0 * (WJ.T @ (W @ V) + params.smoothness_weight * dq_prev + w_lim * v_in)
        # the nearest clearance rows below the activation distance, padded with free rows
        order = np.argsort(d, kind='stable')[:params.max_rows]
        order = order[d[order] < params.activation_distance]
        rows = np.zeros((params.max_rows, n))
        rows[:len(order)] = grads[order]
        G = np.vstack([np.eye(n), rows]) * dt
        lo, hi = np.full(len(G), -np.inf), np.full(len(G), np.inf)
        safe = np.full(len(d), params.safe_distance)
        if params.contact_s > 0.0 and t + dt > end_time:
            safe[inspected_rows] = params.contact_safe_distance
        lo[n:n + len(order)] = safe[order] - d[order]
        row_names = [names[i] for i in range(n)] + [names[n + i] for i in order]
        if solver is None:
            solver = osqp.OSQP()
            solver.setup(_upper_csc(P, upper), g, _dense_csc(G), lo, hi, verbose=False, eps_abs=params.tolerance,
                         eps_rel=params.tolerance, max_iter=20000, polishing=False, warm_starting=True)
        else:
            solver.update(Px=P[upper], q=g, Ax=G.flatten(order='F'))
        # the acceleration limit is a smoothness bound: dropped for a tick where it makes the step infeasible
        for a_max in (params.acceleration_limit, math.inf):
            lo[:n], hi[:n] = _joint_box(q, dq_prev, q_lo, q_hi, v_max, a_max, dt) * dt
            solver.update(l=lo, u=hi)
            res = solver.solve(raise_error=False)
            if res.info.status == 'solved':
                break
        else:
            needed = [i for i in np.flatnonzero(lo > 0.0) if i >= n]
            text = [f'{row_names[i]} ({d[order[i - n]]:.4f} m)' for i in needed]
            raise ArmReferenceError(f't = {t:.3f} s: the IK step has no solution (OSQP: {res.info.status}): the '
                                    f'joint speed and position limits cannot restore '
                                    f'{", ".join(text) or "the clearances"} to their safe distance '
                                    f'({params.safe_distance} m, {params.contact_safe_distance} m to the inspected '
                                    f'pipe in the contact stage)', tuple(row_names[i] for i in needed))
        # the box is met exactly (ADMM meets it to its tolerance only, which would creep past a limit)
        x = np.clip(np.asarray(res.x, dtype=float), lo[:n] / dt, hi[:n] / dt)
        ax = G[:n + len(order)] @ x
        slack = 10.0 * params.tolerance
        binding = [_binding(row_names[i], int(i), hi[i] - ax[i] < slack, v_max, dq_prev, a_max, ax[i] / dt, dt)
                   for i in np.flatnonzero((ax - lo[:len(ax)] < slack) | (hi[:len(ax)] - ax < slack))]
        dqs[k] = x
        V_b = J @ x
        ee_v[k] = np.concatenate([T.rotation @ V_b[:3], T.rotation @ V_b[3:]])
        com_rate[k] = J_c @ x
        dq_prev = x
        q = q + dt * x
    t_end = start_time + plan_steps * dt
    _, T_sw = place(t_end, qs[plan_steps])
    T_end, _, _ = kin.at(qs[plan_steps])
    s_end = plan.sample(t_end)
    e_p, e_r = _pose_error(T_end, s_end.pose if s_end.frame == 'rover' else T_sw * s_end.pose)
    for k in range(steps):
        V_b = pin.log6(pin.SE3(w_R[k], w_p[k]).actInv(pin.SE3(w_R[k + 1], w_p[k + 1]))).vector / dt
        w_v[k] = np.concatenate([w_R[k] @ V_b[:3], w_R[k] @ V_b[3:]])
    return ArmReference(float(start_time), dt, qs, dqs, T_ws0, ee_p, ee_R, ee_v, com, com_rate, w_p, w_R, w_v,
                        float(start_time) + world_after, t_end, travel,
                        min_pipe, min_self, e_p, e_r, worst_p, worst_r)


def build_for_balanced_rover(robot: RobotModel, rover: RoverParams, rack: RackParams, plan: PoseSampler,
                             start_time: float, end_time: float, q0: np.ndarray, initial_theta: float,
                             params: ArmReferenceParams = ArmReferenceParams(),
                             avoidance: AvoidanceParams = AvoidanceParams()) -> ArmReference:
    """:func:`build_arm_reference` with the rover where the MPC holds it.

    The rover placement is :func:`balanced_rover`, from ``initial_theta`` to 0 in
    ``params.rover_settle_s``: what the arm controller node builds.
    """
    placement = balanced_rover(robot, rover, rack, initial_theta, params.rover_settle_s, start_time)
    return build_arm_reference(robot, rack, placement, plan, start_time, end_time, q0, params, avoidance,
                               world_after=params.rover_settle_s)


def rover_pose(rover: RoverParams, rack: RackParams, roll: float) -> pin.SE3:
    """T_W_S: pose of S in W for the rover standing on the support pipe rolled by ``roll``."""
    y, z = geometry.standing_pose(rover, rack.support, roll)
    return pin.SE3(rover_rotation(roll), np.array([0.0, y, z]))


def plan_posture(model: RobotModel, rover: RoverParams, rack: RackParams, plan,
                 initial_theta: float, q0: np.ndarray, params: ArmReferenceParams,
                 avoidance: AvoidanceParams) -> ArmReference:
    """The whole-arm reference q_ref(t) of the plan from the configuration q0.

    With the rover where the MPC holds it (piperack.core.arm_reference.build_for_balanced_rover: from
    ``initial_theta`` to 0).
    """
    return build_for_balanced_rover(model, rover, rack, plan, float(plan.t[0]), plan.duration, q0, initial_theta,
                                    params, avoidance)


def hold_reference(model: RobotModel, data: ModelData, q0: np.ndarray, t: float) -> TrajectorySample:
    """The E-E reference without a plan: the pose of q0, held in the rover frame S.

    So the folded arm keeps its configuration and the robot's CoM stays fixed in S (Sec. 8.1) while the
    rover rolls.
    """
    return TrajectorySample(t, ee_pose(model, data, q0), np.zeros(6), np.zeros(6), 'rover')


def desired_position_in_world(ref: TrajectorySample, rover: RoverParams, rack: RackParams, roll: float) -> np.ndarray:
    """The desired E-E position in W (/arm/status ee_*_des).

    A rover-frame reference is placed with the rover standing at the measured roll.
    """
    if ref.frame == 'world':
        return ref.pose.translation.copy()
    return rover_pose(rover, rack, roll).act(ref.pose.translation)
