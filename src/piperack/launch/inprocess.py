"""A whole scenario in ONE process, without ROS: plant, MPC, arm controller and plan chained as the nodes.

The reference of the distributed system's speed (docs/PERFORMANCE.md) and a cheap way to run a
scenario many times (the physics-settings trade-off).  It reads the same effective scenario as
``piperack run`` (:func:`piperack.launch.prepare.prepare`: file, ``--set`` overrides, duration) and makes
the same core calls in the same order as the nodes in lockstep mode (docs/SYSTEM.md):

- step k, state of t_k: the plant's :class:`~piperack.sim.plant.Measurement` is what plant_node
  publishes (/joint_states, /rover/odom, /probe/wrench, all stamped t_k);
- mpc_node: ``core.com_state`` of the odometry and the arm joints, then
  ``MpcController.step(x, geometry)`` -> u = (u1, tau_w1, tau_w2); the MPC is built from the first
  state's arm configuration;
- arm_controller_node: ``HybridController.step`` with the MPC's request of the PREVIOUS period
  (F_p's moment L u1 about the pipe axis and the wheel torques; zero at step 0), the plan decoded
  through the same ``conversions.DecodedTrajectory`` as the node, its whole-arm reference
  (``arm_reference.plan_posture``, built before the start by the launcher's feasibility check,
  piperack.launch.feasibility, and taken from its cache at the first step) as E-E and posture reference,
  f_des(t_k) of the scenario's force reference when a planner runs (else 0 N and the first E-E pose
  held in S);
- plant_node: ``Plant.step`` with the commands of the step ``run.command_delay_periods`` earlier
  (piperack.runtime.schedule: the answer to t_(k-1) by default, to t_0 at step 0), then the truth
  fields with the avoidance skeleton's clearances at the true rover pose;
- the last state (the end of the run or the fall) is answered by both controllers as the nodes answer
  it (one /mpc/status and /arm/status row per /plant/truth row), and the plant steps no more.

An infeasible case is refused before the start as ``piperack run`` refuses it (InfeasibleCase, one
line: what binds and what would free it).  What is left out is the transport only: no messages, no
executor, no watchdogs (in lockstep nothing is ever late).  The time series have the columns of
/plant/truth, /mpc/status and /arm/status that :func:`piperack.metrics.summarize` reads, so the summary
is the launcher's summary.json.
"""
from __future__ import annotations

import dataclasses
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from piperack import interface, metrics
from piperack.core import model as rm
from piperack.core import rover_dynamics as rd
from piperack.core.arm_reference import desired_position_in_world, hold_reference
from piperack.core.avoidance import AvoidanceParams, build_skeleton
from piperack.core.case2 import plan_case2
from piperack.core.com_state import com_state
from piperack.core.config import ConfigError
from piperack.core.hybrid_control import HybridController, HybridState
from piperack.core.mpc import MpcController
from piperack.core.params import load_description
from piperack.core.stabilization_task import StabilizationRequest
from piperack.core.trajectory import TrajectorySample
from piperack.launch import prepare as launch_prepare
from piperack.launch import scenario as scn
from piperack.launch.feasibility import check_feasible, write_run_world
from piperack.nodes import conversions as cv
from piperack.runtime.reference_cache import arm_reference
from piperack.runtime.schedule import command_step
from piperack.sim.plant import Measurement, Plant, PlantCommand
from piperack.sim.sensors import skeleton_clearances

# The parts whose wall time :func:`run_inprocess` splits out [s per control period].
PARTS = ('plant_step', 'truth', 'mpc', 'arm_controller')


@dataclass
class InProcessResult:
    """One in-process run: the launcher's summary, wall time per part and the time series."""

    summary: dict[str, Any]
    wall_s: float
    sim_s: float
    part_s: dict[str, np.ndarray]                 # part -> per-period wall time [s]
    series: dict[str, dict[str, np.ndarray]] = field(repr=False)   # truth / mpc / arm columns

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s


def effective_scenario(scenario: str | Path, overrides: list[str] = (), duration: float | None = None
                       ) -> tuple[scn.Scenario, dict[str, dict[str | None, Any]]]:
    """The effective scenario of ``piperack run SCENARIO --set ... --duration D`` and its sections."""
    options = launch_prepare.RunOptions(Path(scenario), overrides=list(overrides), duration=duration,
                                    mode='lockstep')
    effective = launch_prepare.prepare(options)
    return effective, scn.validate(effective)


def run_inprocess(scenario: str | Path, overrides: list[str] = (), duration: float | None = None,
                  time_limit_s: float | None = None) -> InProcessResult:
    """Run ``scenario`` (with ``--set``-style ``overrides``, and ``duration`` [s] of sim time) in this
    process, in lockstep, as the nodes would.  ``time_limit_s``: wall time [s] after which the run stops
    with a TimeoutError (checked once per control period; None: no limit)."""
    effective, built = effective_scenario(scenario, overrides, duration)
    if effective.run_params().changes:
        raise ConfigError(f'{scenario}: run.changes: scheduled parameter changes need the node processes '
                          '(piperack run)')
    plant_params = built[interface.PLANT]['plant']
    mpc_params = built[interface.MPC]['mpc']
    arm = built[interface.ARM]
    hybrid = arm['arm_controller']
    if not arm['mpc'].use_arm_force:   # one switch disables F_p end to end, as in arm_controller_node
        hybrid = dataclasses.replace(hybrid, stabilization=dataclasses.replace(hybrid.stabilization,
                                                                               enabled=False))
    force_reference = arm['scenario'].force_reference
    with_planner = interface.PLANNER in effective.nodes
    run_dir = tempfile.TemporaryDirectory()   # the run's world, as long as the plant lives
    try:   # the world with the case's description overrides; an infeasible case refused before start
        world = write_run_world(effective, Path(run_dir.name))
        params_file = effective.write(Path(run_dir.name) / 'scenario.yaml')
        check_feasible(effective, params_file, world)
    except BaseException:
        run_dir.cleanup()
        raise
    desc = load_description(world.description)
    rover, rack = desc.robot.rover, desc.rack
    model = rm.load_robot_model(world.robot_urdf)
    trajectory = None
    if with_planner:
        plan = plan_case2(params_file, model=model)
        # Through the message, as the arm controller receives it (the samples' float64 fields).
        trajectory = cv.parse_trajectory(cv.trajectory_msg(plan.samples(), 0))

    data = rm.create_data(model)                          # the MPC's
    arm_data = rm.create_data(model)                      # the arm controller's
    truth_data = rm.create_data(model)                    # the plant's clearances
    avoidance = AvoidanceParams()
    skeleton = build_skeleton(model.arm, avoidance)
    controller = HybridController(model, rover, rack, hybrid)
    posture = None
    ratio = rack.support.radius / rover.wheel_radius
    period_ns = cv.seconds_to_ns(plant_params.control_period)
    n_steps = int(round(effective.run_params().duration / plant_params.control_period))
    delay = effective.run_params().command_delay_periods

    rows: dict[str, list[dict[str, float]]] = {'truth': [], 'mpc': [], 'arm': []}
    parts = {k: np.zeros(n_steps) for k in PARTS}
    clock = time.perf_counter
    t_start = clock()
    with run_dir, Plant(plant_params, desc, model, world) as plant:
        m = plant.measure()
        counters = {'deadline_misses': 0.0, 'lockstep_timeouts': 0.0, 'commands_rejected': 0.0,
                    'watchdog_holds': 0.0}

        def record_truth(m: Measurement) -> None:
            fields = m.truth_fields()
            fields['min_obstacle_distance_m'], fields['min_self_distance_m'] = skeleton_clearances(
                model, truth_data, skeleton, rack, m.arm_position, m.truth.rover_pose)
            fields.update(counters)
            rows['truth'].append(fields)

        record_truth(m)
        mpc: MpcController | None = None
        state = HybridState()
        held: TrajectorySample | None = None
        request_prev = (0.0, (0.0, 0.0))          # the MPC's (moment L u1, wheel torques) of t_(k-1)
        answers: dict[int, PlantCommand] = {}     # step -> the commands answering its state
        k = 0
        while True:
            if time_limit_s is not None and clock() - t_start > time_limit_s:
                raise TimeoutError(f'wall time limit of {time_limit_s:g} s reached at sim time '
                                   f'{k * plant_params.control_period:.2f} s')
            ns = k * period_ns
            t = cv.ns_to_seconds(ns)
            y, z, roll = m.rover_pose
            vy, vz, vroll = m.rover_twist
            # Through the message, as the nodes receive it (the roll travels as a quaternion).
            odom = cv.parse_odometry(cv.odometry_msg(cv.RoverState(ns, float(y), float(z), float(roll), float(vy),
                                                                   float(vz), float(vroll))))
            q, dq = m.arm_position, m.arm_velocity

            t0 = clock()
            if mpc is None:
                mpc = MpcController(mpc_params, rd.rover_model_from_urdf(model, rover, rack.support, q))
            rs = com_state(model, data, rover, rack.support, odom.origin, odom.roll, odom.origin_rate, odom.roll_dot,
                           q, dq)
            cmd = mpc.step(rs.x, rs.geometry)
            u1, tau1, tau2 = cmd.u
            t1 = clock()
            rows['mpc'].append({'t': t, 'theta': rs.theta, 'u_fp': float(u1), 'u_tau1': float(tau1),
                                'u_tau2': float(tau2), 'solve_ms': 1e3 * cmd.solve_time_s,
                                'iterations': float(cmd.iterations), 'status': cmd.status_code})

            if trajectory is not None:
                if posture is None:   # as arm_controller_node: built at the first step
                    posture, _ = arm_reference(world.arm_reference, model, rover, rack, trajectory,
                                               arm['scenario'].initial_theta, q, arm['arm_reference'],
                                               hybrid.avoidance)   # the launcher's, from its cache
                    controller.set_posture_reference(posture)
                ref = posture.ee_sample(t)
            else:
                if held is None:
                    held = hold_reference(model, arm_data, q, t)
                ref = held
            f_des = force_reference.value(t) if with_planner else 0.0
            moment, wheels = request_prev
            request = StabilizationRequest(moment=moment, wheel_torques=wheels,
                                           wheel_torque_limit=arm['mpc'].wheel_torque_limit,
                                           pipe_to_wheel_ratio=ratio)
            t2 = clock()
            out = controller.step(state, q, dq, odom.roll, odom.roll_dot, ref, f_des, request, m.probe_wrench)
            t3 = clock()
            state = out.state
            d = out.diagnostics
            p_des = desired_position_in_world(ref, rover, rack, odom.roll)
            rows['arm'].append({'t': t, 'lambda': d.lam, 'f_des_N': d.f_des, 'f_meas_N': d.f_meas,
                                'f_assist_N': d.f_assist, 'barrier_rows': float(d.barrier_rows),
                                'ee_pos_err_m': d.ee_pos_err, 'ee_x_des': p_des[0], 'ee_y_des': p_des[1],
                                'ee_z_des': p_des[2], 'step_ms': 1e3 * (t3 - t2)})
            request_prev = (rs.geometry.L * u1, (float(tau1), float(tau2)))
            if k >= n_steps or m.done:   # the nodes answer the last state too; the plant steps no more
                break

            answers[k] = PlantCommand(float(tau1), float(tau2), np.asarray(out.tau, dtype=float))
            applied = answers[command_step(k, delay)]
            answers.pop(k - 2, None)
            t4 = clock()
            m = plant.step(applied)
            t5 = clock()
            k += 1
            record_truth(m)
            t6 = clock()
            parts['mpc'][k - 1] = t1 - t0
            parts['arm_controller'][k - 1] = t3 - t2
            parts['plant_step'][k - 1] = t5 - t4
            parts['truth'][k - 1] = t6 - t5
    wall = clock() - t_start
    series = {key: metrics.columns(v) for key, v in rows.items()}
    sim = float(series['truth']['t'][-1] - series['truth']['t'][0])
    summary = metrics.summarize(series['truth'], series['mpc'], series['arm'], wall_duration_s=wall)
    summary.update({'scenario': effective.path.name, 'overrides': effective.overrides,
                    'physics_rate_hz': plant_params.physics_rate,
                    'solver_iterations': plant_params.solver_iterations})
    return InProcessResult(summary, wall, sim, {name: v[:k] for name, v in parts.items()}, series)
