"""Benchmark of the Section-6 MPC over the Case-1 closed loop (theta0 = -0.1745 rad, F_p disabled).

Per control step (wall time of ``step``): the linear MPC (OSQP), the nonlinear reference (CasADi +
IPOPT), a no-op step (the harness' own overhead) and a box-only OSQP QP with the MPC's variables and
cost; medians, p99s and ratios, for both model forms, plus the closed-loop costs and settling times.
Usage: ``python -m piperack.bench.mpc_bench [--quick] [--out FILE]``; prints JSON.
"""
from __future__ import annotations

import math
import sys

import numpy as np
import osqp
import scipy.sparse as sp

from piperack import resources
from piperack.bench.timing import bench_main
from piperack.core import model as rm
from piperack.core import mpc
from piperack.core import rover_dynamics as rd
from piperack.core.model import CASE1_THETA0, REST_CONFIGURATION
from piperack.core.mpc_params import MpcParams
from piperack.core.params import load_description
from piperack.sim import rover_loop


def _stats(t: np.ndarray) -> dict:
    return {'median_ms': float(np.median(t) * 1e3), 'p99_ms': float(np.percentile(t, 99) * 1e3)}


def _settle_time(run: rover_loop.ClosedLoop, tol: float = 1e-3) -> float:
    out = np.nonzero(np.abs(run.x[:, 0]) >= tol)[0]
    return math.inf if out[-1] + 1 >= len(run.t) else float(run.t[out[-1] + 1])


class _BoxQp:
    """A QP with the linear MPC's variables and cost but only box constraints, updated like it."""

    def __init__(self, ctrl: mpc.MpcController) -> None:
        n = ctrl._P.shape[0]
        P = sp.csc_matrix((ctrl._Px.copy(), ctrl._P.indices, ctrl._P.indptr), shape=ctrl._P.shape)
        self._l, self._u = -np.ones(n), np.ones(n)
        self._solver = osqp.OSQP()
        p = ctrl.params
        self._solver.setup(P, ctrl._q, sp.identity(n, format='csc'), self._l, self._u, eps_abs=p.eps_abs,
                           eps_rel=p.eps_rel, polishing=True, check_termination=5, verbose=False)
        self._cmd = mpc.MpcCommand(u=(0.0, 0.0, 0.0), status='ok', active=(), softened=(), slack_max=0.0,
                                   solve_time_s=0.0, iterations=0, F_n=(0.0,) * 4, tau_bound=(0.0, 0.0))

    def step(self, x: np.ndarray, geo) -> mpc.MpcCommand:
        self._l[0], self._u[0] = x[0], x[0]
        self._solver.update(l=self._l, u=self._u)
        self._solver.solve()
        return self._cmd


def run(quick: bool) -> dict:
    """The benchmark as a JSON-able dict (``quick``: shorter closed loops)."""
    desc = load_description(resources.config_path('robot.yaml'))
    robot = rm.load_robot_model()
    q = np.array(REST_CONFIGURATION)
    com = rm.robot_com(robot, rm.create_data(robot), q)
    rover, pipe = desc.robot.rover, desc.rack.support
    true = rd.rover_model_from_urdf(robot, rover, pipe, q)
    geometry_at = lambda th: rd.standing_geometry(rover, pipe, com, th)  # noqa: E731
    x0 = np.array([CASE1_THETA0, 0.0])
    n_lin, n_nl = (150, 60) if quick else (300, 300)
    out: dict = {'case': 'Case 1, theta0 = -0.1745 rad, F_p disabled', 'steps_linear': n_lin,
                 'steps_nmpc': n_nl, 'I_pipe_kg_m2': true.inertia(geometry_at(0.0).L),
                 'm_L2_kg_m2': true.mass * geometry_at(0.0).L ** 2, 'forms': {}}
    from piperack.core.nmpc_reference import NmpcReference
    for form in ('urdf', 'point_mass'):
        params = MpcParams(use_arm_force=False, model_form=form)
        plant = true.with_form(form)
        ctrl = mpc.MpcController(params, true)
        lin = rover_loop.closed_loop(ctrl.step, plant, geometry_at, x0, n_lin, params.sample_time, params.mu)
        nl = rover_loop.closed_loop(NmpcReference(params, true).step, plant, geometry_at, x0, n_nl,
                                    params.sample_time, params.mu)
        lin_same = rover_loop.closed_loop(mpc.MpcController(params, true).step, plant, geometry_at, x0, n_nl,
                                          params.sample_time, params.mu)
        cmd = mpc.MpcCommand(u=(0.0, 0.0, 0.0), status='ok', active=(), softened=(),
                                              slack_max=0.0, solve_time_s=0.0, iterations=0,
                                              F_n=(0.0,) * 4, tau_bound=(0.0, 0.0))
        noop = rover_loop.closed_loop(lambda x, g: cmd, plant, geometry_at, x0, n_lin, params.sample_time, params.mu)
        box = rover_loop.closed_loop(_BoxQp(ctrl).step, plant, geometry_at, x0, n_lin, params.sample_time, params.mu)
        lin_s, nl_s = _stats(lin.step_time_s), _stats(nl.step_time_s)
        cost_l, cost_n = rover_loop.closed_loop_cost(lin_same, params), rover_loop.closed_loop_cost(nl, params)
        # The point-mass MPC on the physical plant: what the paper's model does on the PyBullet-like robot.
        cross = rover_loop.closed_loop(mpc.MpcController(params, true).step, true.with_form('urdf'), geometry_at,
                                       x0, n_lin, params.sample_time, params.mu) if form == 'point_mass' else None
        out['forms'][form] = {
            'linear_mpc': lin_s, 'nmpc': nl_s, 'noop_step': _stats(noop.step_time_s),
            'box_only_qp': _stats(box.step_time_s),
            'nmpc_over_linear_median': nl_s['median_ms'] / lin_s['median_ms'],
            'linear_over_noop_median': lin_s['median_ms'] / _stats(noop.step_time_s)['median_ms'],
            'linear_over_box_qp_median': lin_s['median_ms'] / _stats(box.step_time_s)['median_ms'],
            'closed_loop_cost_linear': cost_l, 'closed_loop_cost_nmpc': cost_n,
            'cost_rel_diff': abs(cost_l - cost_n) / cost_n,
            'max_theta_diff_rad': float(np.max(np.abs(lin_same.x[:, 0] - nl.x[:, 0]))),
            'settle_time_s': _settle_time(lin), 'theta_ddot0_rad_s2': rd.acceleration(
                plant, geometry_at(CASE1_THETA0), CASE1_THETA0, np.zeros(3)),
            'statuses_linear': sorted(set(lin.statuses)),
        }
        if cross is not None:
            out['forms'][form]['on_urdf_plant_settle_time_s'] = _settle_time(cross)
            out['forms'][form]['on_urdf_plant_cost'] = rover_loop.closed_loop_cost(cross, params)
    return out


def main(argv: list[str] | None = None) -> int:
    return bench_main(run, 'piperack bench mpc', __doc__, argv)


if __name__ == '__main__':
    sys.exit(main())
