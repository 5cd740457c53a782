"""The Section-6 controllers in closed loop on the rover model (6), without PyBullet.

The plant is the continuous-time model (6) of :mod:`piperack.core.rover_dynamics` integrated by RK4
(``rover_dynamics.plant_step``); the controller is any ``step(x, geometry) -> MpcCommand``: the linear
MPC, the nonlinear reference or a benchmark's stand-in.  The MPC tests and benchmarks run Case 1 on it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from piperack.core import rover_dynamics as rd
from piperack.core.geometry import RoverPipeGeometry
from piperack.core.mpc import MpcCommand
from piperack.core.mpc_params import MpcParams
from piperack.core.rover_dynamics import RoverModel


@dataclass(frozen=True)
class ClosedLoop:
    """A closed-loop run: t [s] (n+1), x (n+1, 2), u (n, 3), F_n (n, 4) and tau_bound (n, 2) of the
    plant truth at (x_k, u_k), statuses (n), step_time_s (n) of the controller's step."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    F_n: np.ndarray
    tau_bound: np.ndarray
    statuses: tuple[str, ...]
    step_time_s: np.ndarray


def closed_loop(step: Callable[[np.ndarray, RoverPipeGeometry], MpcCommand], plant: RoverModel,
                geometry_at: Callable[[float], RoverPipeGeometry], x0: np.ndarray, n_steps: int,
                sample_time: float, mu: float, substeps: int = 10,
                moment: float | Callable[[float], float] = 0.0) -> ClosedLoop:
    """Run ``step`` against the continuous-time rover model ``plant`` (RK4, input held over Ts), the
    geometry recomputed from the plant's theta every step; (7), (8) judged on the plant's mass.
    ``moment``: an external moment on the plant about the pipe axis [N m] (unknown to ``step``),
    constant or a function of time [s] held over each period."""
    moment_at = moment if callable(moment) else (lambda t: moment)
    x = np.zeros((n_steps + 1, 2))
    u = np.zeros((n_steps, 3))
    F = np.zeros((n_steps, 4))
    tb = np.zeros((n_steps, 2))
    times = np.zeros(n_steps)
    statuses = []
    x[0] = x0
    for k in range(n_steps):
        geo = geometry_at(float(x[k, 0]))
        t0 = time.perf_counter()
        cmd = step(x[k], geo)
        times[k] = time.perf_counter() - t0
        u[k] = cmd.u
        statuses.append(cmd.status)
        truth = rd.support_constraints(plant, geo, x[k], u[k], mu)
        F[k] = (truth.F_n1, truth.F_n2, truth.F_n3, truth.F_n4)
        tb[k] = (truth.tau_bound_1, truth.tau_bound_2)
        x[k + 1] = rd.plant_step(plant, geo, x[k], u[k], sample_time, substeps, float(moment_at(k * sample_time)))
    return ClosedLoop(t=np.arange(n_steps + 1) * sample_time, x=x, u=u, F_n=F, tau_bound=tb,
                      statuses=tuple(statuses), step_time_s=times)


def closed_loop_cost(run: ClosedLoop, params: MpcParams) -> float:
    """sum_k x_k'Q x_k + u_k'R u_k over the run (the MPC's stage cost on the realised trajectory)."""
    q, r = np.asarray(params.q_diag), np.asarray(params.r_diag)
    return float(np.sum(run.x[:-1] ** 2 * q) + np.sum(run.u ** 2 * r))
