"""`piperack plant`: run the PyBullet plant alone (holding controller or zero torque) and summarise.

Lockstep by default (as fast as the machine allows); ``--realtime`` paces it by the wall clock and
reports deadline overruns; ``--gui`` opens PyBullet's viewer.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from piperack import resources
from piperack.sim.params import load_plant_params
from piperack.sim.plant import Plant, PlantCommand
from piperack.sim.policies import HoldPolicy
from piperack.sim.realtime import run_realtime


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='piperack plant', description=__doc__.splitlines()[0])
    parser.add_argument('--config', type=Path, default=resources.config_path('plant.yaml'))
    parser.add_argument('--policy', choices=('hold', 'zero'), default='hold',
                        help='hold: wheel PD at the initial theta + arm gravity compensation; '
                             'zero: no torque')
    parser.add_argument('--seconds', type=float, default=2.0, help='sim time [s]')
    parser.add_argument('--gui', action='store_true')
    parser.add_argument('--realtime', action='store_true')
    args = parser.parse_args(argv)
    params = load_plant_params(args.config)
    if args.gui:
        params = dataclasses.replace(params, gui=True)
    with Plant(params) as plant:
        hold = HoldPolicy(plant)
        zero = PlantCommand.zero(plant.model.n)
        policy = hold if args.policy == 'hold' else (lambda m: zero)
        theta0 = plant.measure().truth.theta
        max_slip, min_normal = 0.0, float('inf')

        def tracked(m):
            nonlocal max_slip, min_normal
            max_slip = max(max_slip, *(abs(w.slip) for w in m.truth.wheels))
            min_normal = min(min_normal, *(w.normal_force for w in m.truth.wheels)) if m.t > 0 else min_normal
            return policy(m)
        summary: dict = {}
        if args.realtime:
            rep = run_realtime(plant, tracked, args.seconds)
            summary.update(periods=rep.periods, overruns=rep.overruns, max_lateness_s=rep.max_lateness,
                           slip_s=rep.slip, real_time_factor=rep.real_time_factor)
        else:
            m = plant.measure()
            while m.t < args.seconds - 1e-9 and not m.done:
                m = plant.step(tracked(m))
        end = plant.measure()
        summary.update(t=end.t, reason=end.reason or 'none', theta_start=theta0, theta_end=end.truth.theta,
                       max_wheel_slip_mps=max_slip, min_wheel_normal_N=min_normal,
                       arm_contacts=len(end.truth.arm_contacts))
    print(json.dumps(summary, indent=2))
    return 0
