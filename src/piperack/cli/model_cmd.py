"""`piperack model`: summary of the robot model and the Case-1 start-pose geometry (Sec. 4 and 6)."""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from piperack import resources
from piperack.core import geometry
from piperack.core import model as rm
from piperack.core.model import CASE1_THETA0, REST_CONFIGURATION
from piperack.core.params import load_description


def summary(config_path: Path, theta0: float = CASE1_THETA0) -> dict:
    """Model facts and the start-pose geometry as a JSON-able dict."""
    desc = load_description(config_path)
    model = rm.load_robot_model()
    data = rm.create_data(model)
    q = np.array(REST_CONFIGURATION) if model.n == len(REST_CONFIGURATION) else np.zeros(model.n)
    com = rm.robot_com(model, data, q)
    pipe, rover = desc.rack.support, desc.robot.rover
    roll = geometry.roll_for_theta(rover, pipe, com, theta0)
    geo = geometry.rover_pipe_geometry(rover, pipe, geometry.standing_pose(rover, pipe, roll), roll, com)
    return {
        'urdf': str(model.urdf_path.name),
        'arm_joints': model.n,
        'arm_mass_kg': model.arm_mass,
        'rover_mass_kg': model.rover_mass,
        'robot_mass_kg': model.total_mass,
        'reach_m': rm.reach(model, data),
        'home_probe_tip_in_S_m': rm.ee_pose(model, data, np.zeros(model.n)).translation.tolist(),
        'rest_robot_com_in_S_m': com.tolist(),
        'start_pose': {
            'theta_rad': geo.theta, 'rover_roll_rad': roll, 'L_m': geo.L,
            'L1_dx_m': geo.L1_dx, 'L1_sx_m': geo.L1_sx,
            'theta_s_dx_rad': geo.theta_s_dx, 'theta_s_sx_rad': geo.theta_s_sx,
            'gamma_s_dx_rad': geo.gamma_s_dx, 'gamma_s_sx_rad': geo.gamma_s_sx, 'gamma_s_rad': geo.gamma_s,
        },
    }


def format_table(s: dict) -> str:
    rows = [('arm joints', f"{s['arm_joints']}"), ('arm mass', f"{s['arm_mass_kg']:.4f} kg"),
            ('rover mass', f"{s['rover_mass_kg']:.4f} kg"), ('robot mass', f"{s['robot_mass_kg']:.4f} kg"),
            ('reach (turret axis to probe tip)', f"{s['reach_m']:.4f} m")]
    rows += [(f'start pose {k}', f'{v:.5f}') for k, v in s['start_pose'].items()]
    width = max(len(r[0]) for r in rows)
    return '\n'.join(f'{k:<{width}}  {v}' for k, v in rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='piperack model', description=__doc__.splitlines()[0])
    parser.add_argument('--config', type=Path, default=resources.config_path('robot.yaml'))
    parser.add_argument('--theta0', type=float, default=CASE1_THETA0, help='start CoM angle [rad]')
    parser.add_argument('--json', action='store_true', help='print JSON instead of a table')
    args = parser.parse_args(argv)
    s = summary(args.config, args.theta0)
    print(json.dumps(s, indent=2) if args.json else format_table(s))
    return 0 if math.isfinite(s['robot_mass_kg']) else 1
