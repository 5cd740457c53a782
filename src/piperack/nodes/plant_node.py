"""plant_node: the PyBullet plant (piperack.sim.plant) on the ROS graph; it owns sim time.

Each control period k (t_k = k Ts) it publishes /clock = t_k, the measurement (/joint_states,
/rover/odom, /probe/wrench, stamped t_k) and /plant/truth, then steps the physics with the commands
of the schedule below (/rover/wheel_torques from the MPC, /arm/joint_torques from the arm controller,
each stamped with the state it answers).

- lockstep (default): the step waits for both commands it applies, up to ``run.lockstep_timeout_s`` of
  wall time; a timeout is reported on /diagnostics and counted (``lockstep_timeouts``), never a silent
  hang.  After a timeout the input is "degraded": later steps wait one control period for it until
  it is fresh again.
- realtime: period k ends at t0 + (k+1) Ts on the wall clock.  The commands step k applies must arrive
  before it, the physics then runs at once and the state of step k+1 goes out at the period's end;
  commands not in by then, or a step finished after it, are a deadline miss (``deadline_misses``).
  A step finished late moves the schedule on from its end (``run.realtime.manage_overruns``,
  piperack.runtime.schedule.WallClockSchedule): sim time falls behind wall time by the lateness
  (``schedule_slip_ms`` in /plant/truth) instead of later periods being run back to back to catch up.
- watchdog: an input without a fresh command gets its last command for one period, then the safe
  default: wheel hold (a PD brake on the wheel angles where the hold began) and zero-acceleration arm
  hold (tau = h(q, q_dot) of the arm model at the measured roll: gravity compensation), reported as
  WARN; back to OK when commands are fresh again.
- malformed commands (wrong names or lengths, NaN, torques beyond the limits: the controllers never
  exceed them) are rejected with a diagnostic and never applied; a valid command of the same stamp
  still serves the step.
- origin: the commands of one input are one stream (piperack.runtime.gate.OriginRule): a sample that
  does not continue it is judged against the graph, so a foreign publisher is refused and a restarted
  controller's new writer is followed whatever the discovery timing (docs/INTERFACES.md).
- schedule: step k applies the commands answering the state of t_(k - d), d = ``run.command_delay_periods``
  (piperack.runtime.schedule; default 1: control and physics overlap).
- ``state_faults`` (piperack.sim.state_faults, off by default): the fault suite's dropped, delayed or
  reordered state messages to the controllers, counted in ``state_faults_injected``.
- live parameters (piperack.core.parameters; docs/INTERFACES.md "Parameters"): the noise levels
  ``plant.noise.*`` (not the seed), from the measurement the next step ends with.  Everything else,
  the hard torque limits included, is fixed at start.

Start: the plant waits until every subscription of the contract (piperack.interface) for the
run's nodes (``run.nodes``) is matched and, when a launcher runs, for its /launcher/start (it has seen
the whole graph connected), publishes /plant/truth of step 0 once, and re-sends the step-0
measurement every 0.25 s until the step-0 commands arrive (discovery is asynchronous).  End: at
``run.duration`` or when the plant reports a fall, it publishes the last truth and an OK diagnostic
with ``finished=true`` and idles until stopped.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64MultiArray

from piperack import interface, resources
from piperack.core import model as robot_model
from piperack.core.avoidance import AvoidanceParams, build_skeleton
from piperack.interface import RunParams
from piperack.nodes import common
from piperack.nodes import conversions as cv
from piperack.nodes.executor import LeanExecutor
from piperack.runtime.gate import CommandRefused, OriginRule, Writer, check_command
from piperack.runtime.schedule import DeadlineMonitor, WallClockSchedule, command_stamp_ns
from piperack.sim.params import PlantParams
from piperack.sim.plant import Measurement, Plant, PlantCommand
from piperack.sim.sensors import skeleton_clearances
from piperack.sim.state_faults import StateFaults, outgoing

# Wheel hold of the safe default: PD on each equivalent wheel's angle [N m/rad, N m s/rad].
HOLD_KP = 20.0
HOLD_KD = 0.5
HANDSHAKE_PERIOD_S = 0.25
DRAIN_CALLBACKS = 8  # callbacks taken without waiting when behind the realtime schedule
LATE_BLOCK_S = 50e-6
WHEEL, ARM = 'wheel', 'arm'
COMMANDS = {WHEEL: (interface.WHEEL_TORQUES, interface.MPC), ARM: (interface.ARM_TORQUES, interface.ARM)}


def is_brake(cmd: cv.JointVector) -> bool:
    """A wheel command with a velocity field (all 0) asks for the plant's wheel hold instead of its
    effort (docs/INTERFACES.md): the controller has no fresh state, the plant has the wheel angles."""
    return cmd.velocity.size > 0


class PlantNode(common.PiperackNode):
    deferred_scheduling = True   # real-time from the first step on: the start handshake waits seconds
    def __init__(self) -> None:
        super().__init__(interface.PLANT)
        self.run_params = common.load_section(self, RunParams, 'run')
        self.params = common.load_section(self, PlantParams, 'plant', required=False)
        self.state_faults = common.load_section(self, StateFaults, 'state_faults', required=False)
        self.plant = Plant(self.params, world=resources.world_files(self.run_params.world_dir))
        self.model = self.plant.model
        self.model_data = robot_model.create_data(self.model)
        self.avoidance = AvoidanceParams()
        self.skeleton = build_skeleton(self.model.arm, self.avoidance)
        self.arm_names = self.model.joint_names
        self.joint_names = tuple(self.arm_names) + robot_model.WHEEL_JOINTS
        self.period_ns = cv.seconds_to_ns(self.params.control_period)
        self.n_steps = int(round(self.run_params.duration / self.params.control_period))
        self.wheel_limit = self.params.wheel_torque_limit
        self.arm_limit = np.minimum(self.params.arm_torque_limit, self.model.effort_limit)

        self.delay = self.run_params.command_delay_periods
        self.pub_clock = self.create_publisher(Clock, interface.CLOCK, common.RELIABLE)
        self.pub_joints = self.create_publisher(JointState, interface.JOINT_STATES, common.RELIABLE)
        self.pub_odom = self.create_publisher(Odometry, interface.ODOM, common.RELIABLE)
        self.pub_wrench = self.create_publisher(WrenchStamped, interface.PROBE_WRENCH, common.RELIABLE)
        self.pub_truth = self.create_publisher(Float64MultiArray, interface.TRUTH, common.SERIES)
        # Depth 10: a valid command must not be pushed out by a burst from a faulty publisher.
        self.create_subscription(JointState, interface.WHEEL_TORQUES, self._on_wheels, common.RELIABLE)
        self.create_subscription(JointState, interface.ARM_TORQUES, self._on_arm, common.RELIABLE)
        self.origin = {key: OriginRule(node) for key, (_, node) in COMMANDS.items()}
        self.started = interface.LAUNCHER not in self.run_params.nodes
        self.sub_start = self.create_subscription(Empty, interface.START, self._on_start, common.LATCHED)

        # Valid commands by stamp: with the plant a period ahead, the answers to t_(k-1) and t_k can both
        # be in before step k takes the first.
        self.commands: dict[str, dict[int, cv.JointVector]] = {WHEEL: {}, ARM: {}}
        self.applied: dict[str, np.ndarray | None] = {WHEEL: None, ARM: None}
        self.missing = {WHEEL: 0, ARM: 0}       # consecutive periods without a fresh command
        self.degraded = {WHEEL: False, ARM: False}
        self.hold_wheel_angle: np.ndarray | None = None
        self.counters = {'deadline_misses': 0, 'lockstep_timeouts': 0, 'commands_rejected': 0,
                         'watchdog_holds': 0}
        if self.state_faults.active:
            self.counters['state_faults_injected'] = 0
        # Of the step just taken; realtime: period_late_ms, how late its state went out against its period's
        # deadline, and schedule_slip_ms, how far the schedule has moved on after late periods so far.
        self.timing = {'command_wait_ms': math.nan, 'plant_step_ms': math.nan, 'period_late_ms': math.nan,
                       'schedule_slip_ms': 0.0}
        self.deadlines = DeadlineMonitor()
        self.published_at = time.monotonic()
        self.k = 0
        self.measurement = self.plant.measure()
        self.sent: dict[int, Measurement] = {0: self.measurement}  # the measurements a delayed state needs

    # -- inputs ------------------------------------------------------------------------------------
    def _on_start(self, msg: Empty) -> None:
        self.started = True

    def _on_wheels(self, msg: JointState, info: dict) -> None:
        self._accept(WHEEL, msg, info, cv.EQUIVALENT_WHEELS, self.wheel_limit)

    def _on_arm(self, msg: JointState, info: dict) -> None:
        self._accept(ARM, msg, info, self.arm_names, self.arm_limit)

    def _accept(self, key: str, msg: JointState, info: dict, names, limit) -> None:
        """Keep a command for its step if the gate lets it through (piperack.runtime.gate); a refused
        one is counted and said, and the step keeps the valid command of its stamp if there is one."""
        topic = COMMANDS[key][0]
        try:
            cmd = cv.parse_joint_state(msg, names, require=('effort',))
            check_command(cmd.names, cmd.effort, cmd.velocity, limit, cmd.stamp_ns, self.k * self.period_ns,
                          wheel=key == WHEEL)
            foreign = self.origin[key].check(int(info['publication_sequence_number']),
                                             lambda: self._writers(topic))
            if foreign:
                raise CommandRefused(foreign)
        except (cv.Rejected, CommandRefused) as exc:
            self.counters['commands_rejected'] += 1
            self.reject(topic, str(exc))
            return
        store = self.commands[key]
        store[cmd.stamp_ns] = cmd
        for old in [t for t in store if t < self._due_stamp() - self.period_ns]:
            del store[old]

    def _due_stamp(self) -> int:
        """The stamp of the commands step k applies (the answer to the state of t_(k - delay))."""
        return command_stamp_ns(self.k, self.delay, self.period_ns)

    def _due(self, key: str) -> cv.JointVector:
        return self.commands[key][self._due_stamp()]

    def _writers(self, topic: str) -> list[Writer]:
        return [Writer(tuple(i.endpoint_gid), i.node_name)
                for i in self.get_publishers_info_by_topic(self.resolve_topic_name(topic))]

    def _fresh(self, key: str) -> bool:
        """The command step k applies has arrived."""
        return self._due_stamp() in self.commands[key]

    # -- outputs -----------------------------------------------------------------------------------
    def _publish_state(self, m: Measurement) -> None:
        """/clock of step k and the controllers' state: the measurement of step k, unless the state
        faults send other steps' instead (``sent`` keeps the ones a delay needs)."""
        self.published_at = time.monotonic()
        self.pub_clock.publish(cv.clock_msg(self.k * self.period_ns))
        self.sent[self.k] = m
        steps = outgoing(self.state_faults, self.params.control_period, self.k)
        if steps != (self.k,):
            self.counters['state_faults_injected'] += 1
        for j in steps:
            self._publish_measurement(j * self.period_ns, self.sent[j])
        for old in [j for j in self.sent if j < self.k - self.state_faults.delay_steps - 1]:
            del self.sent[old]

    def _publish_measurement(self, ns: int, m: Measurement) -> None:
        self.pub_joints.publish(cv.joint_state_msg(
            ns, self.joint_names, np.concatenate([m.arm_position, m.wheel_position]),
            np.concatenate([m.arm_velocity, m.wheel_velocity]), np.concatenate([m.arm_effort, m.wheel_effort])))
        y, z, roll = m.rover_pose
        vy, vz, vroll = m.rover_twist
        self.pub_odom.publish(cv.odometry_msg(cv.RoverState(ns, y, z, roll, vy, vz, vroll)))
        self.pub_wrench.publish(cv.wrench_msg(ns, cv.PROBE_FRAME, m.probe_wrench))

    def _publish_truth(self, m: Measurement) -> None:
        fields = m.truth_fields()
        fields['min_obstacle_distance_m'], fields['min_self_distance_m'] = skeleton_clearances(
            self.model, self.model_data, self.skeleton, self.plant.description.rack, m.arm_position,
            m.truth.rover_pose)
        fields.update({k: float(v) for k, v in self.counters.items()})
        fields.update(self.timing)
        self.pub_truth.publish(cv.labelled_msg(fields))

    # -- the command of one step -------------------------------------------------------------------
    def _command(self) -> PlantCommand:
        m = self.measurement
        holds = []
        values = {}
        for key in (WHEEL, ARM):
            if self._fresh(key):
                self.missing[key] = 0
                self.degraded[key] = False
                self.applied[key] = (self._wheel_brake(m) if key == WHEEL and is_brake(self._due(key))
                                     else self._due(key).effort)
            else:
                self.missing[key] += 1
                if self.missing[key] > 1 or self.applied[key] is None:
                    self.applied[key] = self._safe(key, m)
                    holds.append(key)
            values[key] = self.applied[key]
        if WHEEL not in holds and not (self._fresh(WHEEL) and is_brake(self._due(WHEEL))):
            self.hold_wheel_angle = None
        if holds:
            self.counters['watchdog_holds'] += 1
            self.diagnostics.report('WARN', f'no fresh command: safe default for {" and ".join(holds)}',
                                    step=self.k, **{f'{k}_missing_periods': self.missing[k] for k in holds})
        elif self.missing[WHEEL] or self.missing[ARM]:
            late = [k for k in (WHEEL, ARM) if self.missing[k]]
            self.diagnostics.report('WARN', f'no fresh command: last one held for {" and ".join(late)}',
                                    step=self.k)
        elif self.diagnostics.level == 'WARN':
            self.diagnostics.report('OK', 'running', step=self.k)
        tau_w = values[WHEEL]
        return PlantCommand(float(tau_w[0]), float(tau_w[1]), np.asarray(values[ARM], dtype=float))

    def _wheel_brake(self, m: Measurement) -> np.ndarray:
        """Wheel hold: PD on each equivalent wheel's angle where the hold began (the rover cannot roll)."""
        angle = np.array([m.wheel_position[0], m.wheel_position[2]])
        rate = np.array([m.wheel_velocity[0], m.wheel_velocity[2]])
        if self.hold_wheel_angle is None:
            self.hold_wheel_angle = angle
        tau = -HOLD_KP * (angle - self.hold_wheel_angle) - HOLD_KD * rate
        return np.clip(tau, -self.wheel_limit, self.wheel_limit)

    def _safe(self, key: str, m: Measurement) -> np.ndarray:
        if key == WHEEL:
            return self._wheel_brake(m)
        h = robot_model.nonlinear_effects(self.model, self.model_data, m.arm_position, m.arm_velocity,
                                 float(m.rover_pose[2]))
        return np.clip(h, -self.arm_limit, self.arm_limit)

    # -- the loop ----------------------------------------------------------------------------------
    def run(self, executor: LeanExecutor) -> None:
        self._wait_for_graph(executor)
        self._publish_truth(self.measurement)
        self._handshake(executor)
        self.ready()
        realtime = self.run_params.mode == 'realtime'
        self.diagnostics.report('OK', 'running', mode=self.run_params.mode, steps=self.n_steps)
        schedule = WallClockSchedule(time.monotonic(), self.params.control_period,
                                     self.run_params.realtime.manage_overruns)
        while self.k < self.n_steps and not self.measurement.done:
            due = schedule.due(self.k)
            late = self._await_realtime(executor, due) if realtime else self._await_lockstep(executor)
            # Wall-time observability (not physics): state out -> both commands in, and the physics step.
            self.timing['command_wait_ms'] = 1e3 * (time.monotonic() - self.published_at)
            self._apply_parameters()
            t_step = time.monotonic()
            self.measurement = self.plant.step(self._command())
            self.timing['plant_step_ms'] = 1e3 * (time.monotonic() - t_step)
            if realtime:
                self._judge_realtime(self._pace(due, late) or late)
                schedule.overrun(self.k, time.monotonic())
            self.k += 1
            self._publish_state(self.measurement)
            if realtime:
                self.timing['period_late_ms'] = 1e3 * (self.published_at - due)
                self.timing['schedule_slip_ms'] = 1e3 * schedule.slip
            self._publish_truth(self.measurement)
        reason = self.measurement.reason or 'duration reached'
        self.diagnostics.report('OK', f'finished: {reason} at t = {self.measurement.t:.2f} s', finished='true',
                                reason=reason, steps=self.k, **self.counters)
        executor.spin()

    def _apply_parameters(self) -> None:
        """The live noise levels changed since the last step (piperack.core.parameters), from the
        measurement this step ends with."""
        if self.parameter_changes(self.k * self.params.control_period):
            self.params = common.load_section(self, PlantParams, 'plant', required=False)
            self.plant.set_noise(self.params.noise)

    def _start_writer(self) -> str:
        """Where the launcher's start is stuck, as this plant sees it: its writer not discovered (DDS
        discovery), discovered but not matched (QoS), or matched with its latched sample not received
        (delivery; a launcher publishes it once it sees the graph connected)."""
        if interface.LAUNCHER not in {w.node for w in self._writers(interface.START)}:
            return 'its writer not discovered'
        matched = self.sub_start.get_publisher_count() > 0
        return f'its writer discovered and {"matched, its sample not received" if matched else "not matched"}'

    def _wait_for_graph(self, executor: LeanExecutor) -> None:
        """Until every contract edge from this plant to the run's nodes is discovered and matched."""
        running = set(self.run_params.nodes) or set(interface.REQUIRED_NODES)
        edges = [e for e in interface.expected_edges(running) if e[1] == interface.PLANT]
        publishers = {interface.CLOCK: self.pub_clock, interface.JOINT_STATES: self.pub_joints,
                      interface.ODOM: self.pub_odom, interface.PROBE_WRENCH: self.pub_wrench,
                      interface.TRUTH: self.pub_truth}
        deadline = time.monotonic() + self.run_params.startup_timeout_s
        self.diagnostics.report('OK', 'waiting for the graph', nodes=','.join(sorted(running)))
        while True:
            missing = []
            for topic, _, sub in edges:
                subs = {i.node_name for i in self.get_subscriptions_info_by_topic(self.resolve_topic_name(topic))}
                if sub not in subs or publishers[topic].get_subscription_count() < len(subs):
                    missing.append(f'{topic} -> {sub}')
            for topic, pub in COMMANDS.values():
                if pub in running and pub not in {w.node for w in self._writers(topic)}:
                    missing.append(f'{pub} -> {topic}')
            if not self.started:
                missing.append(f'{interface.LAUNCHER} -> /launcher/start')
            if not missing:
                return
            if time.monotonic() > deadline:
                if not self.started:
                    missing[-1] += f' ({self._start_writer()})'
                raise TimeoutError(f'graph not connected after {self.run_params.startup_timeout_s:.0f} s: '
                                   f'{", ".join(missing)}')
            executor.spin_once(timeout_sec=0.05)

    def _handshake(self, executor: LeanExecutor) -> None:
        deadline = time.monotonic() + self.run_params.startup_timeout_s
        while not (self._fresh(WHEEL) and self._fresh(ARM)):
            self._publish_state(self.measurement)
            resend = time.monotonic() + HANDSHAKE_PERIOD_S
            while time.monotonic() < resend and not (self._fresh(WHEEL) and self._fresh(ARM)):
                executor.spin_once(timeout_sec=0.01)
            if time.monotonic() > deadline:
                absent = [self.resolve_topic_name(COMMANDS[k][0]) for k in (WHEEL, ARM) if not self._fresh(k)]
                raise TimeoutError(f'no step-0 command on {", ".join(absent)} after '
                                   f'{self.run_params.startup_timeout_s:.0f} s')

    def _await_lockstep(self, executor: LeanExecutor) -> bool:
        start = time.monotonic()
        while not (self._fresh(WHEEL) and self._fresh(ARM)):
            waiting = [k for k in (WHEEL, ARM) if not self._fresh(k)]
            limit = self.params.control_period if all(self.degraded[k] for k in waiting) \
                else self.run_params.lockstep_timeout_s
            remaining = start + limit - time.monotonic()
            if remaining <= 0.0:
                fresh_timeout = [k for k in waiting if not self.degraded[k]]
                if fresh_timeout:
                    self.counters['lockstep_timeouts'] += 1
                    for k in fresh_timeout:
                        self.degraded[k] = True
                    self.diagnostics.report('WARN', f'lockstep timeout: no {" and ".join(fresh_timeout)} command '
                                            f'for step {self.k} within {limit:.2f} s', step=self.k)
                return True
            executor.spin_once(timeout_sec=remaining)
        return False

    def _await_realtime(self, executor: LeanExecutor, due: float) -> bool:
        """Wait for the commands of step k until ``due``; True (a deadline miss) if they are late."""
        while not (self._fresh(WHEEL) and self._fresh(ARM)):
            remaining = due - time.monotonic()
            if remaining <= 0.0:
                # Behind schedule: still take what has already arrived, without waiting.
                for _ in range(DRAIN_CALLBACKS):
                    executor.spin_once(timeout_sec=0.0)
                if self._fresh(WHEEL) and self._fresh(ARM):
                    break
                self.counters['deadline_misses'] += 1
                return True
            executor.spin_once(timeout_sec=remaining)
        return False

    def _pace(self, due: float, missed: bool) -> bool:
        """Publish step k+1 no earlier than its wall-clock time; finishing the step after it is a miss
        (True).  Sim time never jumps: a late step is followed by the next one (the schedule's
        overrun, :meth:`run`)."""
        remaining = due - time.monotonic()
        if remaining > 0.0:
            time.sleep(remaining)
            return False
        # A late period still blocks once, briefly: a real-time process's RLIMIT_RTTIME counts its CPU
        # without a blocking call (piperack.runtime.scheduling), and a plant behind its schedule must
        # not be taken for one that spins.
        time.sleep(LATE_BLOCK_S)
        if not missed:
            self.counters['deadline_misses'] += 1
        return True

    def _judge_realtime(self, missed: bool) -> None:
        """Say loudly (ERROR on /diagnostics) when the run falls behind real time, and when it keeps it
        again (piperack.runtime.schedule.DeadlineMonitor)."""
        if not self.deadlines.record(missed):
            return
        if self.deadlines.behind:
            self.diagnostics.report('ERROR', f'behind real time: {100 * self.deadlines.ratio:.0f} % of the last '
                                    f'{self.deadlines.window} periods missed their deadline (the machine cannot '
                                    'run this graph at its rate; use lockstep for results)', step=self.k,
                                    deadline_misses=self.counters['deadline_misses'])
        else:
            self.diagnostics.report('OK', 'keeping real time again', step=self.k,
                                    deadline_misses=self.counters['deadline_misses'])

def main(args: list[str] | None = None) -> int:
    return common.main_for(PlantNode, args)


if __name__ == '__main__':
    sys.exit(main())
