"""Benchmark of the Sec. 7 controller step (eqs. 11-17) for the 21-joint arm.

Times ``HybridController.step`` with every level active (motion + force blend, rover-stabilising task,
avoidance) at the first inspection configuration with a moving reference, and, in the same run, the
reference: Pinocchio's own RNEA + CRBA + Jacobians (the dynamics any Cartesian inverse-dynamics step
needs) without anything of ours, so the ratio says what the control law costs on top.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from piperack.bench.timing import machine, stats_us, time_calls
from piperack.core.model import REST_CONFIGURATION
from piperack.core import model as rm
from piperack.core.hybrid_control import HybridController, HybridState
from piperack.core.params import RackParams, RoverParams
from piperack.core.stabilization_task import StabilizationRequest
from piperack.core.trajectory import TrajectorySample


def run(quick: bool = False) -> dict:
    m = rm.load_robot_model()
    q = np.array(REST_CONFIGURATION)
    q[1] = math.pi / 2
    dq = np.random.default_rng(0).uniform(-0.2, 0.2, m.n)
    T = rm.ee_pose(m, rm.create_data(m), q)
    ref = TrajectorySample(0.0, T * pin.exp6(pin.Motion(np.array([0.005, 0.0, 0.002, 0.0, 0.01, 0.0]))),
                           np.array([0.02, 0.0, -0.01, 0.05, 0.0, 0.0]), np.zeros(6), 'rover')
    ctl = HybridController(m, RoverParams(), RackParams())
    state = HybridState(0.1, 0.3)
    request = StabilizationRequest(moment=0.5, wheel_torques=(0.4, -0.3))
    wrench = np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])
    repeats = 300 if quick else 3000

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
    return {'benchmark': 'controller', 'arm_joints': m.n, 'active_tasks': list(d.active_tasks),
            'controller_step': ours, 'pinocchio_rnea_crba_jacobians': ref_t,
            'ratio_median': ours['median_us'] / ref_t['median_us'],
            'target_median_us': 1000.0, 'meets_target': ours['median_us'] <= 1000.0, 'machine': machine()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='piperack bench controller', description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true')
    parser.add_argument('--out', type=Path)
    args = parser.parse_args(argv)
    result = run(args.quick)
    text = json.dumps(result, indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + '\n')
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
