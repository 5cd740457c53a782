"""`piperack assist SCENARIO`: does the arm's help (F_p, priority 2) let weaker wheels hold the rover?

Measures, for the scenario's start (docs/STABILIZATION.md, "The bound"):

- the wheel torque per side that holds the start angle statically, tau_hold = M g L |sin theta_0| /
  (2 R_p / R_w) (model 6 at rest);
- the internal-motion bound of piperack.core.internal_motion: the largest rate at which the arm's own
  motion moves the CoM angle at fixed momentum, with the E-E pose held and free, at the joints' speed
  limits;
- in the physics plant (the in-process lockstep chain, piperack.launch.inprocess), the smallest wheel
  torque limit (``mpc.wheel_torque_limit`` = ``plant.wheel_torque_limit``) that still holds the rover,
  by bisection, with F_p enabled (``mpc.use_arm_force`` and the arm's priority-2 task
  ``arm_controller.stabilization.enabled``) and disabled.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from piperack import interface, resources
from piperack.core import model as rm
from piperack.core import rover_dynamics as rd
from piperack.core.arm_reference import rover_pose
from piperack.core.config import check_output_file
from piperack.core.geometry import roll_for_theta
from piperack.core.internal_motion import internal_angle_jacobian, max_internal_angle_rate
from piperack.core.params import load_description
from piperack.core.stabilization_task import arm_moment
from piperack.launch.inprocess import effective_scenario, run_inprocess


def start_bounds(scenario: Path, overrides: list[str]) -> dict[str, float]:
    """tau_hold and the internal-motion bounds [rad/s] at the scenario's initial state."""
    _, built = effective_scenario(scenario, overrides)
    plant = built[interface.PLANT]['plant']
    theta0 = plant.initial_theta
    q = np.array(plant.initial_arm_configuration, dtype=float)
    desc = load_description(resources.config_path('robot.yaml'))
    rover, rack = desc.robot.rover, desc.rack
    robot = rm.load_robot_model()
    data = rm.create_data(robot)
    roll = roll_for_theta(rover, rack.support, rm.robot_com(robot, data, q), theta0)
    robot.arm.gravity.linear = rm.gravity_in_rover_frame(roll)   # arm_moment reads the gravity in S
    o = rover_pose(rover, rack, roll).inverse().act(np.array([0.0, *rack.support.center]))
    am = arm_moment(robot.arm, data.arm, q, np.zeros(robot.n), o)
    I_pipe = rd.pipe_axis_inertia(robot, rover, rack.support, q, theta0)
    im = internal_angle_jacobian(robot, data, q, o, am.A_o, I_pipe)
    J = rm.body_jacobian(robot, data, q)
    v = np.array(robot.velocity_limit, dtype=float)
    L = float(np.linalg.norm((rm.robot_com(robot, data, q) - o)[1:]))
    ratio = rack.support.radius / rover.wheel_radius
    return {'theta_0_rad': theta0, 'L_m': L, 'I_pipe_kgm2': I_pipe,
            'tau_hold_Nm': robot.total_mass * rm.GRAVITY * L * abs(math.sin(theta0)) / (2.0 * ratio),
            'internal_rate_ee_held_radps': max_internal_angle_rate(im.e, J, v),
            'internal_rate_free_radps': max_internal_angle_rate(im.e, None, v),
            'static_shift_rate_ee_held_radps': max_internal_angle_rate(im.dtheta_dq, J, v)}


def holds(scenario: Path, overrides: list[str], tau: float, arm_force: bool) -> bool:
    """Whether the rover stays on the pipe with wheel torque limit ``tau`` [N m] (plant and MPC)."""
    switch = 'true' if arm_force else 'false'
    ov = overrides + [f'mpc.wheel_torque_limit={tau:.6g}', f'plant.wheel_torque_limit={tau:.6g}',
                      f'mpc.use_arm_force={switch}', f'arm_controller.stabilization.enabled={switch}']
    return not run_inprocess(scenario, ov).summary['fell']


def holding_threshold(scenario: Path, overrides: list[str], arm_force: bool, low: float, high: float,
                      tol: float) -> float:
    """The smallest wheel torque limit in [low, high] that holds, to ``tol`` [N m] (nan: none holds)."""
    if not holds(scenario, overrides, high, arm_force):
        return float('nan')
    while high - low > tol:
        mid = 0.5 * (low + high)
        low, high = (low, mid) if holds(scenario, overrides, mid, arm_force) else (mid, high)
    return high


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='piperack assist', description=__doc__.split('\n')[0])
    parser.add_argument('scenario', type=Path, nargs='?', default=resources.config_path('case1_stabilization.yaml'))
    parser.add_argument('--set', dest='overrides', action='append', default=[], metavar='KEY=VALUE')
    parser.add_argument('--low', type=float, default=0.2, help='lowest wheel torque limit tried [N m]')
    parser.add_argument('--high', type=float, default=1.0, help='highest wheel torque limit tried [N m]')
    parser.add_argument('--tol', type=float, default=0.005, help='bisection tolerance [N m]')
    parser.add_argument('--out', type=Path, help='write the result as JSON')
    args = parser.parse_args(argv)
    if args.out:
        check_output_file(args.out, '--out')
    result = start_bounds(args.scenario, args.overrides)
    for key, arm_force in (('threshold_with_arm_force_Nm', True), ('threshold_without_arm_force_Nm', False)):
        result[key] = holding_threshold(args.scenario, args.overrides, arm_force, args.low, args.high, args.tol)
    width = max(map(len, result))
    for key, value in result.items():
        print(f'{key:<{width}}  {value:.4g}')
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + '\n')
    return 0
