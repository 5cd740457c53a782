"""Benchmark of the PyBullet plant, headless: physics step, control period and real-time factor.

The rover holds its start pose theta0 = -0.1745 rad (wheel PD + gravity feed-forward, the arm in its
rest configuration under Pinocchio gravity compensation), as in a closed-loop run.  Two runs of the
same scenario in one process:

- ``plant_period``: ``Plant.step`` = clipping, torques re-applied before each of the ``substeps``
  physics steps, then sensing (joint states, CoM/theta, contacts, probe wrench, noise, fall checks);
- ``bare_period``: the same loop timing only the ``substeps`` bare ``stepSimulation`` calls (the
  reference, measured in the same run).

The controllers' work (computing the commands) is outside both timings.  Real-time factor = control
period / median plant period.
"""
from __future__ import annotations

import sys
import time

import numpy as np
import pybullet as p

from piperack.bench.timing import bench_main, machine, stats_us
from piperack.core import model as rm
from piperack.sim.params import PlantParams
from piperack.sim.plant import Plant
from piperack.sim.policies import HoldPolicy


def _time_plant(plant: Plant, policy: HoldPolicy, periods: int) -> np.ndarray:
    out = np.empty(periods)
    m = plant.reset()
    clock = time.perf_counter
    for k in range(periods):
        cmd = policy(m)
        t0 = clock()
        m = plant.step(cmd)
        out[k] = clock() - t0
        if m.done:
            m = plant.reset()
    return out


def _time_bare(plant: Plant, policy: HoldPolicy, periods: int) -> tuple[np.ndarray, np.ndarray]:
    """Per period: the sum of the bare stepSimulation times, and each single step's time."""
    period_s = np.empty(periods)
    steps = np.empty(periods * plant.params.substeps)
    m = plant.reset()
    w = plant.world
    actuated = list(w.wheel_joints + w.arm_joints)
    clock = time.perf_counter
    i = 0
    for k in range(periods):
        cmd = policy(m)
        forces = [0.5 * cmd.tau_w1] * 2 + [0.5 * cmd.tau_w2] * 2 + list(cmd.tau_arm)
        total = 0.0
        for _ in range(plant.params.substeps):
            p.setJointMotorControlArray(w.robot, actuated, p.TORQUE_CONTROL, forces=forces,
                                        physicsClientId=w.client)
            t0 = clock()
            p.stepSimulation(physicsClientId=w.client)
            dt = clock() - t0
            steps[i] = dt
            i += 1
            total += dt
        period_s[k] = total
        m = plant._measure()      # the plant's own sensing, untimed: the policy needs the state
    return period_s, steps


def run(quick: bool = False) -> dict:
    params = PlantParams()
    periods = 100 if quick else 1000
    model = rm.load_robot_model()
    with Plant(params, model=model) as plant:
        policy = HoldPolicy(plant)
        _time_plant(plant, policy, 10)                       # warm-up
        plant_s = _time_plant(plant, policy, periods)
        bare_s, step_s = _time_bare(plant, policy, periods)
        end = plant.measure()
    ours, bare = stats_us(plant_s), stats_us(bare_s)
    return {
        'benchmark': 'plant', 'headless': True, 'physics_rate_hz': params.physics_rate,
        'control_period_s': params.control_period, 'substeps': params.substeps,
        'solver_iterations': params.solver_iterations, 'periods': periods,
        'physics_step': stats_us(step_s), 'bare_period': bare, 'plant_period': ours,
        'ratio_median': ours['median_us'] / bare['median_us'],
        'real_time_factor': params.control_period / (ours['median_us'] * 1e-6),
        'held_theta_error_rad': abs(end.truth.theta - params.initial_theta), 'machine': machine(),
    }


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench plant', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
