"""Benchmark of the Sec. 4 model for the 21-joint arm: FK + Jacobian + B + h + CoM per call.

The reference measured in the same run is Pinocchio's raw calls (forwardKinematics, computeFrameJacobian,
crba, nonLinearEffects, centerOfMass) without piperack's wrappers, so the ratio shows the wrappers' cost.
"""
from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin

from piperack.bench.timing import bench_main, machine, stats_us, time_calls
from piperack.core import model as rm


def run(quick: bool = False) -> dict:
    m = rm.load_robot_model()
    data = rm.create_data(m)
    rng = np.random.default_rng(0)
    q, v = rng.uniform(-0.5, 0.5, m.n), rng.normal(size=m.n)
    repeats = 500 if quick else 5000

    def wrapped():
        rm.ee_pose(m, data, q)
        rm.spatial_jacobian(m, data, q)
        rm.mass_matrix(m, data, q)
        rm.nonlinear_effects(m, data, q, v, 0.1)
        rm.robot_com(m, data, q)

    raw_data = m.arm.createData()

    def raw():
        pin.forwardKinematics(m.arm, raw_data, q)
        pin.updateFramePlacements(m.arm, raw_data)
        pin.computeFrameJacobian(m.arm, raw_data, q, m.ee_frame, pin.WORLD)
        pin.crba(m.arm, raw_data, q)
        pin.nonLinearEffects(m.arm, raw_data, q, v)
        pin.centerOfMass(m.arm, raw_data, q)

    ours, ref = stats_us(time_calls(wrapped, repeats)), stats_us(time_calls(raw, repeats))
    return {'benchmark': 'model', 'arm_joints': m.n, 'model_step': ours, 'pinocchio_raw': ref,
            'ratio_median': ours['median_us'] / ref['median_us'], 'machine': machine()}


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench model', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
