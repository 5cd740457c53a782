"""mpc_node: the Section-6 MPC (piperack.core.mpc) on the ROS graph.

Inputs /joint_states and /rover/odom (validated, kept by stamp: piperack.runtime.pairing); when both
of one stamp t_k are in, one MPC step runs in the callback that completed the pair (lockstep: every
period in order; realtime: the newest complete one): x = [theta, theta_dot] and the geometry from
piperack.core.com_state, u = MpcController.step(x, geometry).  Outputs, stamped t_k:
/rover/wheel_torques (tau_w1, tau_w2), /mpc/stabilizing_force (F_p in W: u1 along t_0 at the CoM, and
its moment L u1 about the pipe axis) and /mpc/status.

Live parameters (piperack.core.parameters; docs/INTERFACES.md "Parameters"): ``mpc.wheel_torque_limit``
(at most the plant's), ``mpc.disturbance_filter``, ``mpc.theta_filter``; applied at the next step
(MpcController.retune).  Every other parameter is fixed at start.

A repeated stamp (the plant re-sends step 0 until the graph answers) gets the cached answer again, so
the controller state advances once per step.  Watchdog (on sim time, no /clock subscription of its
own: PiperackNode.on_sim_time): without a valid state
for more than 5 control periods, it sends the brake request (velocity 0 on /rover/wheel_torques: the
plant holds the wheels on its own wheel angles), F_p = 0, and reports WARN.
"""
from __future__ import annotations

import math
import sys

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from piperack import interface, resources
from piperack.core import model as robot_model
from piperack.core.com_state import ComState, com_state
from piperack.core.mpc import MpcCommand, MpcController
from piperack.core.mpc_params import MpcParams
from piperack.core.params import load_description
from piperack.core.rover_dynamics import rover_model_from_urdf
from piperack.interface import RunParams
from piperack.nodes import common
from piperack.nodes import conversions as cv
from piperack.runtime.pairing import StampedInputs
from piperack.runtime.watchdog import Freshness, held_period_answered

JOINTS, ODOM = 'joints', 'odom'
WATCHDOG_PERIODS = 5


class MpcNode(common.PiperackNode):
    deferred_scheduling = True   # the controller is built from the first state
    def __init__(self) -> None:
        super().__init__(interface.MPC)
        self.params = common.load_section(self, MpcParams, 'mpc', required=False)
        run = common.load_section(self, RunParams, 'run')
        self.lockstep = run.mode == 'lockstep'
        world = resources.world_files(run.world_dir)
        desc = load_description(world.description)
        self.rover, self.pipe = desc.robot.rover, desc.rack.support
        self.model = robot_model.load_robot_model(world.robot_urdf)
        self.data = robot_model.create_data(self.model)
        self.arm_names = self.model.joint_names
        self.joint_names = tuple(self.arm_names) + robot_model.WHEEL_JOINTS
        self.period_ns = cv.seconds_to_ns(self.params.sample_time)
        self.controller: MpcController | None = None  # built from the first state's arm configuration
        self.freshness = Freshness(self.period_ns, WATCHDOG_PERIODS)
        self.inputs = StampedInputs((JOINTS, ODOM))
        self.answered_ns = -1
        self.answer: tuple[JointState, WrenchStamped] | None = None

        self.pub_wheels = self.create_publisher(JointState, interface.WHEEL_TORQUES, common.REQUESTS)
        self.pub_force = self.create_publisher(WrenchStamped, interface.STABILIZING_FORCE, common.REQUESTS)
        self.pub_status = self.create_publisher(Float64MultiArray, interface.MPC_STATUS, common.SERIES)
        self.create_subscription(JointState, interface.JOINT_STATES, self._on_joints, common.STATE)
        self.create_subscription(Odometry, interface.ODOM, self._on_odom, common.STATE)
        self.on_sim_time(self._on_time)
        self.diagnostics.report('OK', 'waiting for state')

    def _on_joints(self, msg: JointState) -> None:
        try:
            joints = cv.parse_joint_state(msg, self.joint_names)
        except cv.Rejected as exc:
            self.reject(interface.JOINT_STATES, str(exc))
            return
        if joints.stamp_ns == self.answered_ns and self.answer is not None:
            # The plant re-sends the state it waits for (the start handshake): answer it again.
            self.pub_wheels.publish(self.answer[0])
            self.pub_force.publish(self.answer[1])
            return
        self.inputs.put(JOINTS, joints.stamp_ns, joints)
        self._step_due()

    def _on_odom(self, msg: Odometry) -> None:
        try:
            odom = cv.parse_odometry(msg)
        except cv.Rejected as exc:
            self.reject(interface.ODOM, str(exc))
            return
        self.inputs.put(ODOM, odom.stamp_ns, odom)
        self._step_due()

    def _step_due(self) -> None:
        while (ns := self.inputs.due(self.answered_ns, oldest_first=self.lockstep)) is not None:
            got = self.inputs.take(ns)
            self._step(got[JOINTS], got[ODOM])

    def _step(self, j: cv.JointVector, o: cv.RoverState) -> None:
        n = len(self.arm_names)
        q, dq = j.position[:n], j.velocity[:n]
        if self.parameter_changes(cv.ns_to_seconds(j.stamp_ns)):   # live ones (piperack.core.parameters)
            self.params = common.load_section(self, MpcParams, 'mpc', required=False)
            if self.controller is not None:
                self.controller.retune(self.params)
        if self.controller is None:
            self.controller = MpcController(
                self.params, rover_model_from_urdf(self.model, self.rover, self.pipe, q))
        state = com_state(self.model, self.data, self.rover, self.pipe, o.origin, o.roll, o.origin_rate, o.roll_dot,
                          q, dq)
        cmd = self.controller.step(state.x, state.geometry)
        self.freshness.update(j.stamp_ns)
        self._publish(j.stamp_ns, state, cmd)
        # Published on every change of level or message only (common.Diagnostics).
        if cmd.status == 'ok':
            self.diagnostics.report('OK', 'running', status=cmd.status)
        elif cmd.ok:
            self.diagnostics.report('WARN', f'MPC constraints softened: {", ".join(cmd.softened)}',
                                    slack_max=f'{cmd.slack_max:.3g}', step_ns=j.stamp_ns)
        else:
            self.diagnostics.report('WARN', f'MPC fallback: {cmd.status}', step_ns=j.stamp_ns)

    def _publish(self, ns: int, state: ComState, cmd: MpcCommand) -> None:
        u1, tau1, tau2 = cmd.u
        th, L = state.theta, state.geometry.L
        wheels = cv.joint_state_msg(ns, cv.EQUIVALENT_WHEELS, effort=(tau1, tau2))
        # F_p = u1 t_0 with t_0 = (-cos theta, -sin theta) (y, z of W); moment about the pipe axis L u1.
        force = cv.wrench_msg(ns, cv.WORLD_FRAME, (0.0, -u1 * math.cos(th), -u1 * math.sin(th), L * u1, 0.0, 0.0))
        # The first answer is computed (the controller is built from the first state): real-time from now
        # on, before it goes out, so that the scheduling's set-up (mlockall) is over when the plant starts.
        self.ready()
        self.pub_wheels.publish(wheels)
        self.pub_force.publish(force)
        self.answered_ns, self.answer = ns, (wheels, force)
        F = cmd.F_n
        self.pub_status.publish(cv.labelled_msg({
            't': cv.ns_to_seconds(ns), 'theta': th, 'theta_dot': state.theta_dot,
            'u_fp': u1, 'u_tau1': tau1, 'u_tau2': tau2,
            'F_n1': F[0], 'F_n2': F[1], 'F_n3': F[2], 'F_n4': F[3],
            'tau1_bound': cmd.tau_bound[0], 'tau2_bound': cmd.tau_bound[1],
            'wheel_limit': self.params.wheel_torque_limit,
            'solve_ms': 1e3 * cmd.solve_time_s, 'status': cmd.status_code,
            'slack_max': cmd.slack_max, 'iterations': float(cmd.iterations), 'L': L,
            'hold': 0.0}))

    def _on_time(self, now: int) -> None:
        if self.freshness.needs_hold(now, self.answered_ns):
            self._hold(now)

    def _hold(self, now: int) -> None:
        """Safe command without fresh state: the brake request (velocity 0) on /rover/wheel_torques, so
        the plant holds the wheels on its own fresh wheel angles (the rover cannot roll), and F_p = 0.
        A torque computed here would be open loop on a stale state: a fixed static torque lets the
        rover fall (tests/faults/test_stale_state.py)."""
        wheels = cv.joint_state_msg(now, cv.EQUIVALENT_WHEELS, velocity=(0.0, 0.0), effort=(0.0, 0.0))
        force = cv.wrench_msg(now, cv.WORLD_FRAME, (0.0,) * 6)
        self.pub_wheels.publish(wheels)
        self.pub_force.publish(force)
        self.answered_ns, self.answer = held_period_answered(now, self.period_ns), None
        self.diagnostics.report('WARN', f'no fresh state for more than {WATCHDOG_PERIODS} control periods: '
                                'wheel brake requested from the plant, F_p = 0',
                                age_periods=f'{self.freshness.age_periods(now):.0f}')


def main(args: list[str] | None = None) -> int:
    return common.main_for(MpcNode, args)


if __name__ == '__main__':
    sys.exit(main())
