"""How cost grows with the work: MPC step vs horizon K, arm controller step vs number of arm joints.

- MPC: the Case-1 closed loop of mpc_bench (theta0 = -0.1745 rad, URDF model form) with every
  constraint of Case 2 (F_p on: ``use_arm_force``), horizon K = 10, 20, 50, 100 (the authors' code
  used 100); median and p99 of ``MpcController.step`` (update + solve) [ms].
- Arm controller: arms of 9, 21 and 41 joints (6, 18 and 38 modules: joints = modules + 3) generated
  from config/robot.yaml with only ``robot.arm.n_modules`` changed (piperack.urdf.generate into a
  temporary directory, then ``load_robot_model``); controller_bench's step and its Pinocchio floor.
The lockstep real-time factor vs physics rate is physics_bench's (the same in-process runs).
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

from piperack import resources
from piperack.bench.controller_bench import time_step
from piperack.bench.timing import bench_main, machine
from piperack.core import model as rm
from piperack.core import mpc
from piperack.core import rover_dynamics as rd
from piperack.core.mpc_params import MpcParams
from piperack.core.params import load_description
from piperack.sim import rover_loop
from piperack.urdf import generate

HORIZONS = (10, 20, 50, 100)
ARM_JOINTS = (9, 21, 41)
JOINTS_PER_MODULE_OFFSET = 3   # turret, tilt and roll joints before the modules (ArmParams.n_joints)


def mpc_vs_horizon(horizons=HORIZONS, steps: int = 150) -> list[dict]:
    desc = load_description(resources.config_path('robot.yaml'))
    robot = rm.load_robot_model()
    q = np.array(rm.REST_CONFIGURATION)
    com = rm.robot_com(robot, rm.create_data(robot), q)
    rover, pipe = desc.robot.rover, desc.rack.support
    true = rd.rover_model_from_urdf(robot, rover, pipe, q)
    geometry_at = lambda th: rd.standing_geometry(rover, pipe, com, th)  # noqa: E731
    out = []
    for K in horizons:
        params = MpcParams(horizon=K)
        ctrl = mpc.MpcController(params, true)
        loop = rover_loop.closed_loop(ctrl.step, true, geometry_at, np.array([rm.CASE1_THETA0, 0.0]), steps,
                                      params.sample_time, params.mu)
        t = loop.step_time_s
        out.append({'horizon': K, 'steps': steps, 'median_ms': float(np.median(t) * 1e3),
                    'p99_ms': float(np.percentile(t, 99) * 1e3),
                    'statuses': sorted(set(loop.statuses)), 'cost': rover_loop.closed_loop_cost(loop, params)})
    base = out[0]['median_ms']
    for row in out:
        row['over_K10'] = row['median_ms'] / base
    return out


def arm_model(n_joints: int, workdir: Path) -> rm.RobotModel:
    """The arm of ``n_joints`` joints: config/robot.yaml with n_modules changed, generated and loaded."""
    tree = yaml.safe_load(resources.config_path('robot.yaml').read_text())
    tree['/**']['ros__parameters']['robot']['arm']['n_modules'] = n_joints - JOINTS_PER_MODULE_OFFSET
    config = workdir / f'robot_{n_joints}.yaml'
    config.write_text(yaml.safe_dump(tree))
    robot_urdf, _ = generate(config, workdir / f'urdf_{n_joints}')
    return rm.load_robot_model(robot_urdf)


def controller_vs_joints(joints=ARM_JOINTS, repeats: int = 300) -> list[dict]:
    out = []
    with tempfile.TemporaryDirectory(prefix='scaling_') as tmp:
        for n in joints:
            m = arm_model(n, Path(tmp))
            ours, floor, tasks = time_step(m, repeats)
            out.append({'arm_joints': m.n, 'modules': m.n - JOINTS_PER_MODULE_OFFSET,
                        'median_us': ours['median_us'], 'p99_us': ours['p99_us'],
                        'pinocchio_floor_median_us': floor['median_us'],
                        'ratio_median': ours['median_us'] / floor['median_us'], 'active_tasks': list(tasks)})
    return out


def run(quick: bool = False) -> dict:
    return {'benchmark': 'scaling', 'mpc_vs_horizon': mpc_vs_horizon(steps=100 if quick else 300),
            'controller_vs_joints': controller_vs_joints(repeats=200 if quick else 2000), 'machine': machine()}


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench scaling', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
