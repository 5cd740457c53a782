"""arm_controller_node: the Section-7 hybrid motion/force controller (piperack.core.hybrid_control).

Inputs (validated, the state kept by stamp: piperack.runtime.pairing): /joint_states, /rover/odom,
/probe/wrench of step t_k; the plan
/planner/ee_trajectory (latched); the MPC's /mpc/stabilizing_force and /rover/wheel_torques.  One
controller step runs in the callback that completes step t_k and publishes /arm/joint_torques and
/arm/status stamped t_k.

Short chain: the MPC and this controller both answer the plant's state of t_k in parallel, so this
controller uses the MPC's request (F_p's moment about the pipe axis and the wheel torques) of the
PREVIOUS period t_(k-1), one control period old (docs/SYSTEM.md).  In lockstep it waits for exactly
that message (when an MPC runs), so runs are deterministic; in realtime it takes the latest request
(at most 5 periods old).  At step 0 the request is zero.

Reference: when a planner runs (the controller answers only once it has the plan), the whole-arm
reference of the plan (piperack.core.arm_reference: q_ref(t) by sequential differential IK within the
joint limits and clearances, with the rover where the MPC holds it; ``arm_reference`` section), built
once at the first step from the measured configuration: its E-E motion (in S) is the E-E task's
reference and q_ref the posture task's; the launcher's, from the run's cache, when it was built from
the same inputs (piperack.runtime.reference_cache: bit-identical, computed once per run).
Without a planner, the E-E pose of the first measured state, held in the rover frame S (Case 1: the
arm stays folded and the CoM fixed in S).  Priority 2 (the arm
helping the rover) is on when ``arm_controller.stabilization.enabled`` and the MPC may use the arm
(``mpc.use_arm_force``, read from the shared block): one switch disables F_p end to end.

Live parameters (piperack.core.parameters; docs/INTERFACES.md "Parameters"): the gains of eqs. (12),
(13) and the posture task, and the force levels ``scenario.force_reference.levels_N`` (a new level is
reached by a quintic ramp from the reference's value: ForceSchedule.retarget); applied at the next
step.  It follows mpc_node's ``mpc.wheel_torque_limit`` (from /parameter_events).

A repeated stamp gets the cached answer again.  Watchdog (on sim time, no /clock subscription of its
own: PiperackNode.on_sim_time): without a valid state
for more than 5 control periods it holds tau = g(q) of the last valid state (gravity compensation,
zero-acceleration hold) and reports WARN.
"""
from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from piperack import interface, resources
from piperack.core import model as robot_model
from piperack.core.arm_params import ArmReferenceParams, HybridParams
from piperack.core.arm_reference import desired_position_in_world, hold_reference
from piperack.core.case2 import ScenarioConfig
from piperack.core.hybrid_control import HybridController, HybridState
from piperack.core.mpc_params import MpcParams
from piperack.core.params import load_description
from piperack.core.stabilization_task import StabilizationRequest
from piperack.core.trajectory import TrajectorySample
from piperack.interface import RunParams
from piperack.nodes import common
from piperack.nodes import conversions as cv
from piperack.runtime.pairing import StampedInputs
from piperack.runtime.reference_cache import arm_reference
from piperack.runtime.watchdog import Freshness, held_period_answered

WATCHDOG_PERIODS = 5
JOINTS, ODOM, WRENCH = 'joints', 'odom', 'wrench'
LEVELS = 'scenario.force_reference.levels_N'


class ArmControllerNode(common.PiperackNode):
    deferred_scheduling = True   # the whole-arm reference is built at the first step
    def __init__(self) -> None:
        super().__init__(interface.ARM)
        params, mpc = self._hybrid_params()
        self.scenario = common.load_section(self, ScenarioConfig, 'scenario', required=False)
        self.force = self.scenario.force_reference.schedule()
        self.reference_params = common.load_section(self, ArmReferenceParams, 'arm_reference', required=False)
        run = common.load_section(self, RunParams, 'run')
        self.params = params
        self.mpc_params = mpc
        self.with_planner = interface.PLANNER in run.nodes
        self.with_mpc = interface.MPC in run.nodes or not run.nodes
        self.lockstep = run.mode == 'lockstep'
        self.world = resources.world_files(run.world_dir)
        desc = load_description(self.world.description)
        self.rover, self.rack = desc.robot.rover, desc.rack
        self.model = robot_model.load_robot_model(self.world.robot_urdf)
        self.data = robot_model.create_data(self.model)
        self.controller = HybridController(self.model, self.rover, self.rack, params)
        self.state = HybridState()
        self.arm_names = self.model.joint_names
        self.joint_names = tuple(self.arm_names) + robot_model.WHEEL_JOINTS
        self.period_ns = cv.seconds_to_ns(params.period)
        self.freshness = Freshness(self.period_ns, WATCHDOG_PERIODS)
        self.ratio = self.rack.support.radius / self.rover.wheel_radius

        self.inputs = StampedInputs((JOINTS, ODOM, WRENCH))
        # The MPC's answers by stamp: F_p's moment about the pipe axis, and the wheel torques (the MPC may
        # answer step k before this controller has taken step k, so one slot is not enough).
        self.moments: dict[int, float] = {}
        self.wheel_torques: dict[int, tuple[float, float]] = {}
        self.trajectory: cv.DecodedTrajectory | None = None
        self.hold_reference: TrajectorySample | None = None
        self.posture = None   # ArmReference of the plan, built at the first step
        self.answered_ns = -1
        self.answer: JointState | None = None
        self.last_q: tuple[np.ndarray, float] | None = None

        self.pub_tau = self.create_publisher(JointState, interface.ARM_TORQUES, common.RELIABLE)
        self.pub_status = self.create_publisher(Float64MultiArray, interface.ARM_STATUS, common.SERIES)
        self.create_subscription(JointState, interface.JOINT_STATES, self._on_joints, common.STATE)
        self.create_subscription(Odometry, interface.ODOM, self._on_odom, common.STATE)
        self.create_subscription(WrenchStamped, interface.PROBE_WRENCH, self._on_wrench, common.STATE)
        # The MPC's answers keep their history: the one of t_(k-1) must survive the arrival of t_k's.
        self.create_subscription(WrenchStamped, interface.STABILIZING_FORCE, self._on_force, common.REQUESTS)
        self.create_subscription(JointState, interface.WHEEL_TORQUES, self._on_wheels, common.REQUESTS)
        self.create_subscription(MultiDOFJointTrajectory, interface.EE_TRAJECTORY, self._on_trajectory,
                                 common.LATCHED)
        self.on_sim_time(self._on_time)
        self.diagnostics.report('OK', 'waiting for state' + (' and the plan' if self.with_planner else ''))

    def _hybrid_params(self) -> tuple[HybridParams, MpcParams]:
        """The controller's sections as the parameters now hold them; priority 2 off when the MPC may
        not use the arm (``mpc.use_arm_force``)."""
        params = common.load_section(self, HybridParams, 'arm_controller', required=False)
        mpc = common.load_section(self, MpcParams, 'mpc', required=False)
        if not mpc.use_arm_force:
            params = dataclasses.replace(params, stabilization=dataclasses.replace(params.stabilization,
                                                                                   enabled=False))
        return params, mpc

    def _apply_parameters(self, t: float) -> None:
        """The live parameters changed since the last step (piperack.core.parameters): new gains, the
        MPC's wheel limit (followed), new force levels as a ramp from f_des(t) (ForceSchedule.retarget)."""
        changes = self.parameter_changes(t)
        if not changes:
            return
        self.params, self.mpc_params = self._hybrid_params()
        self.controller.retune(self.params)
        for change in changes:
            if change.name == LEVELS:
                self.force = self.force.retarget(t, tuple(change.new))

    # -- inputs ------------------------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        try:
            joints = cv.parse_joint_state(msg, self.joint_names)
        except cv.Rejected as exc:
            return self.reject(interface.JOINT_STATES, str(exc))
        if joints.stamp_ns == self.answered_ns and self.answer is not None:
            # The plant re-sends the state it waits for (the start handshake): answer it again.
            self.pub_tau.publish(self.answer)
            return
        self.inputs.put(JOINTS, joints.stamp_ns, joints)
        self._maybe_step()

    def _on_odom(self, msg: Odometry) -> None:
        try:
            odom = cv.parse_odometry(msg)
        except cv.Rejected as exc:
            return self.reject(interface.ODOM, str(exc))
        self.inputs.put(ODOM, odom.stamp_ns, odom)
        self._maybe_step()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        try:
            wrench = cv.parse_wrench(msg, cv.PROBE_FRAME)
        except cv.Rejected as exc:
            return self.reject(interface.PROBE_WRENCH, str(exc))
        self.inputs.put(WRENCH, cv.stamp_ns(msg.header.stamp), wrench)
        self._maybe_step()

    def _on_force(self, msg: WrenchStamped) -> None:
        try:
            w = cv.parse_wrench(msg, cv.WORLD_FRAME)
        except cv.Rejected as exc:
            return self.reject(interface.STABILIZING_FORCE, str(exc))
        self._keep(self.moments, cv.stamp_ns(msg.header.stamp), float(w[3]))
        self._maybe_step()

    def _on_wheels(self, msg: JointState) -> None:
        try:
            cmd = cv.parse_joint_state(msg, cv.EQUIVALENT_WHEELS, require=('effort',))
        except cv.Rejected as exc:
            return self.reject(interface.WHEEL_TORQUES, str(exc))
        self._keep(self.wheel_torques, cmd.stamp_ns, (float(cmd.effort[0]), float(cmd.effort[1])))
        self._maybe_step()

    def _on_trajectory(self, msg: MultiDOFJointTrajectory) -> None:
        try:
            self.trajectory = cv.parse_trajectory(msg)
        except cv.Rejected as exc:
            return self.reject(interface.EE_TRAJECTORY, str(exc))
        self.diagnostics.report('OK', 'plan received', samples=len(self.trajectory.t),
                                duration_s=f'{self.trajectory.duration:.3f}')
        self._maybe_step()

    # -- the step ----------------------------------------------------------------------------------
    def _maybe_step(self) -> None:
        """Answer every complete state that is due (lockstep: in order, each once the MPC's answer to
        the period before it is in; realtime: the newest)."""
        if self.with_planner and self.trajectory is None:
            return
        while (ns := self.inputs.due(self.answered_ns, oldest_first=self.lockstep)) is not None:
            previous = ns - self.period_ns
            if self.lockstep and self.with_mpc and ns > 0 and any(
                    previous not in store and max(store, default=-1) < previous
                    for store in (self.moments, self.wheel_torques)):
                return  # the MPC's answer to the previous step is still in flight on one of its topics
            # Each topic arrives in order: one that already holds a later stamp but not this one will never
            # bring it (the MPC was restarted and skipped that period); its request is then zero, as at
            # step 0.
            got = self.inputs.take(ns)
            self._step(ns, got[JOINTS], got[ODOM], got[WRENCH])

    def _keep(self, store: dict, stamp: int, value) -> None:
        store[stamp] = value
        for old in [s for s in store if s < stamp - WATCHDOG_PERIODS * self.period_ns]:
            del store[old]

    def _request(self, ns: int) -> StabilizationRequest:
        """The MPC's request of the previous period t_(k-1) (lockstep: exactly that one, zero at step
        0); realtime: the newest one older than t_k, if at most WATCHDOG_PERIODS periods old."""
        if self.lockstep:
            stamp = ns - self.period_ns
        else:
            older = [s for s in self.moments if s < ns and s in self.wheel_torques]
            stamp = max(older) if older else -1
        if (stamp < 0 or stamp < ns - WATCHDOG_PERIODS * self.period_ns or stamp not in self.moments
                or stamp not in self.wheel_torques):
            moment, wheels = 0.0, (0.0, 0.0)
        else:
            moment, wheels = self.moments[stamp], self.wheel_torques[stamp]
        return StabilizationRequest(moment=moment, wheel_torques=wheels,
                                    wheel_torque_limit=self.mpc_params.wheel_torque_limit,
                                    pipe_to_wheel_ratio=self.ratio)

    def _build_posture(self, q0: np.ndarray) -> None:
        t0 = time.perf_counter()
        posture, cached = arm_reference(self.world.arm_reference, self.model, self.rover, self.rack,
                                        self.trajectory, self.scenario.initial_theta, q0, self.reference_params,
                                        self.params.avoidance)
        self.controller.set_posture_reference(posture)
        self.posture = posture
        self.diagnostics.report('OK', 'whole-arm reference ' + ('loaded (the run\'s cache)' if cached else 'built'),
                                build_s=f'{time.perf_counter() - t0:.2f}',
                                min_pipe_clearance_m=f'{posture.min_pipe_distance:.4f}',
                                min_self_clearance_m=f'{posture.min_self_distance:.4f}',
                                max_position_error_m=f'{posture.max_position_error:.2e}')

    def _reference(self, t: float, q: np.ndarray, roll: float) -> TrajectorySample:
        if self.trajectory is not None:
            if self.posture is None:
                self._build_posture(q)
            return self.posture.ee_sample(t)
        if self.hold_reference is None:
            self.hold_reference = hold_reference(self.model, self.data, q, t)
        return self.hold_reference

    def _step(self, ns: int, j: cv.JointVector, o: cv.RoverState, wrench: np.ndarray) -> None:
        n = len(self.arm_names)
        q, dq = j.position[:n], j.velocity[:n]
        t = cv.ns_to_seconds(ns)
        self._apply_parameters(t)
        ref = self._reference(t, q, o.roll)
        f_des = self.force.value(t) if self.with_planner else 0.0
        request = self._request(ns)
        t0 = time.perf_counter()
        out = self.controller.step(self.state, q, dq, o.roll, o.roll_dot, ref, f_des, request, wrench)
        step_ms = 1e3 * (time.perf_counter() - t0)
        self.state = out.state
        self.freshness.update(ns)
        self.last_q = (q.copy(), o.roll)
        msg = cv.joint_state_msg(ns, self.arm_names, effort=out.tau)
        # The first answer is computed (the whole-arm reference is built): real-time from now on, before it
        # goes out, so that the scheduling's set-up (mlockall) is over when the plant starts.
        self.ready()
        self.pub_tau.publish(msg)
        self.answered_ns, self.answer = ns, msg
        d = out.diagnostics
        p_des = desired_position_in_world(ref, self.rover, self.rack, o.roll)
        self.pub_status.publish(cv.labelled_msg({
            't': t, 'lambda': d.lam, 'f_des_N': d.f_des, 'f_meas_N': d.f_meas, 'ee_pos_err_m': d.ee_pos_err,
            'ee_rot_err_rad': d.ee_rot_err, 'ee_x_des': p_des[0], 'ee_y_des': p_des[1], 'ee_z_des': p_des[2],
            'cond_J': d.cond_J, 'damping': d.damping, 'min_obstacle_distance_m': d.min_obstacle_distance,
            'min_self_distance_m': d.min_self_distance, 'step_ms': step_ms, 'saturated': float(d.saturated),
            'surface_distance_m': d.surface_distance, 'arm_moment_Nm': d.arm_moment,
            'static_moment_Nm': d.static_moment, 'stabilization_scale': d.stabilization_scale,
            'request_moment_Nm': request.moment, 'f_assist_N': d.f_assist,
            'barrier_rows': float(d.barrier_rows), 'hold': 0.0}))
        # Published on every change of level or message only (common.Diagnostics).
        if d.barrier_rows < 0:
            self.diagnostics.report('WARN', 'd0 barrier: its QP gave no answer; the step went on without it')
        elif d.damping > 0.0:
            self.diagnostics.report('WARN', 'E-E task near a singularity: damped least squares',
                                    cond_J=f'{d.cond_J:.3g}', damping=f'{d.damping:.3g}')
        else:
            self.diagnostics.report('OK', 'running', tasks=','.join(d.active_tasks))

    def _on_time(self, now: int) -> None:
        if not self.freshness.needs_hold(now, self.answered_ns):
            return
        q, roll = self.last_q
        tau = np.clip(robot_model.gravity_torques(self.model, self.data, q, roll), -self.controller.limit,
                      self.controller.limit)
        msg = cv.joint_state_msg(now, self.arm_names, effort=tau)
        self.pub_tau.publish(msg)
        self.answered_ns, self.answer = held_period_answered(now, self.period_ns), None
        self.diagnostics.report('WARN', f'no fresh state for more than {WATCHDOG_PERIODS} control periods: '
                                'gravity-compensation hold', age_periods=f'{self.freshness.age_periods(now):.0f}')


def main(args: list[str] | None = None) -> int:
    return common.main_for(ArmControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
