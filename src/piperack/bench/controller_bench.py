"""Benchmark of the Sec. 7 controller step (eqs. 11-17) for the 21-joint arm.

Times ``HybridController.step`` with every level active (motion + force blend, rover-stabilising task,
avoidance) at the first inspection configuration with a moving reference, and, in the same run, the
reference: Pinocchio's own RNEA + CRBA + Jacobians (the dynamics any Cartesian inverse-dynamics step
needs) without anything of ours, so the ratio says what the control law costs on top.
"""
from __future__ import annotations

import math
import sys

import numpy as np
import pinocchio as pin

from piperack.bench.timing import bench_main, machine, stats_us, time_calls
from piperack.core import model as rm
from piperack.core.hybrid_control import HybridController, HybridState
from piperack.core.model import REST_CONFIGURATION
from piperack.core.params import RackParams, RoverParams
from piperack.core.stabilization_task import StabilizationRequest
from piperack.core.trajectory import TrajectorySample


def controller_configuration(n: int) -> np.ndarray:
    """The benchmark's arm configuration for ``n`` joints: the rest configuration with the tilt joint at
    90 deg (the first inspection posture); for another arm length the rest angles of the modules are
    resampled along the arm, so the arm's shape stays the same."""
    rest = np.array(REST_CONFIGURATION)
    q = np.interp(np.linspace(0.0, 1.0, n), np.linspace(0.0, 1.0, rest.size), rest)
    q[:3] = rest[:3]
    q[1] = math.pi / 2
    return q


def time_step(m: rm.RobotModel, repeats: int) -> tuple[dict, dict, tuple[str, ...]]:
    """(controller step, Pinocchio floor) stats [us] and the active tasks, for the arm model ``m``."""
    q = controller_configuration(m.n)
    dq = np.random.default_rng(0).uniform(-0.2, 0.2, m.n)
    T = rm.ee_pose(m, rm.create_data(m), q)
    ref = TrajectorySample(0.0, T * pin.exp6(pin.Motion(np.array([0.005, 0.0, 0.002, 0.0, 0.01, 0.0]))),
                           np.array([0.02, 0.0, -0.01, 0.05, 0.0, 0.0]), np.zeros(6), 'rover')
    ctl = HybridController(m, RoverParams(), RackParams())
    state = HybridState(0.1, 0.3)
    request = StabilizationRequest(moment=0.5, wheel_torques=(0.4, -0.3))
    wrench = np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])

    def step():
        ctl.step(state, q, dq, -0.05, 0.01, ref, 3.0, request, wrench)

    raw = m.arm.createData()
    zero = np.zeros(m.n)

    def pinocchio_only():
        pin.rnea(m.arm, raw, q, dq, zero)
        pin.crba(m.arm, raw, q)
        pin.computeJointJacobians(m.arm, raw, q)
        pin.updateFramePlacements(m.arm, raw)
        pin.getFrameJacobian(m.arm, raw, m.ee_frame, pin.LOCAL)

    ours, ref_t = stats_us(time_calls(step, repeats)), stats_us(time_calls(pinocchio_only, repeats))
    d = ctl.step(state, q, dq, -0.05, 0.01, ref, 3.0, request, wrench).diagnostics
    return ours, ref_t, tuple(d.active_tasks)


def run(quick: bool = False) -> dict:
    m = rm.load_robot_model()
    ours, ref_t, tasks = time_step(m, 300 if quick else 3000)
    return {'benchmark': 'controller', 'arm_joints': m.n, 'active_tasks': list(tasks),
            'controller_step': ours, 'pinocchio_rnea_crba_jacobians': ref_t,
            'ratio_median': ours['median_us'] / ref_t['median_us'], 'machine': machine()}


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench controller', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
