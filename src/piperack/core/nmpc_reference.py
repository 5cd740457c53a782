"""Nonlinear reference of the Section-6 MPC, solved by CasADi + IPOPT.

The problem of :mod:`piperack.core.mpc` with the nonlinear dynamics (6) and constraints (7), (8) along
the horizon, solved by CasADi + IPOPT.

Only tests and benchmarks use it (to validate the linear MPC and to measure the speed ratio); casadi is
imported lazily, so piperack.core does not depend on it.  Same decision variables, cost, terminal
ingredients (here x_K'P x_K <= delta as the exact quadratic constraint) and slack families, each with
the same exact L1 weights; the geometry is held over the horizon, as in the linear MPC.
"""
from __future__ import annotations

import math
import time

import numpy as np

from piperack.core import rover_dynamics as rd
from piperack.core.geometry import RoverPipeGeometry
from piperack.core.mpc import MpcCommand, terminal_weight
from piperack.core.mpc_params import MpcParams
from piperack.core.mpc_qp import SOFT_FAMILIES
from piperack.core.rover_dynamics import RoverModel

# Parameter vector: x_bar (2), alpha, beta (3), mg, n_u1, n_u2, t_u (3), tan_gamma, k1, k2, P (3 entries).
_NP = 2 + 1 + 3 + 1 + 2 + 3 + 3 + 3


class NmpcReference:
    """Nonlinear MPC with the same interface as :class:`piperack.core.mpc.MpcController`."""

    def __init__(self, params: MpcParams, rover_model: RoverModel) -> None:
        import casadi as ca

        self.params = params
        self.model = rover_model.with_form(params.model_form, params.mass_scale)
        K, Ts, ns = params.horizon, params.sample_time, len(SOFT_FAMILIES)
        X = ca.SX.sym('X', 2, K + 1)
        U = ca.SX.sym('U', 3, K)
        S = ca.SX.sym('S', ns)
        p = ca.SX.sym('p', _NP)
        xb, alpha, beta = p[0:2], p[2], p[3:6]
        mg, nu1, nu2, tu, tg, k1, k2 = p[6], p[7], p[8], p[9:12], p[12], p[13], p[14]
        P = ca.vertcat(ca.horzcat(p[15], p[16]), ca.horzcat(p[16], p[17]))
        Q, R = np.diag(params.q_diag), np.diag(params.r_diag)
        cost = params.sigma * ca.mtimes([X[:, K].T, P, X[:, K]])
        g, lbg, ubg = [X[:, 0] - xb], [0.0, 0.0], [0.0, 0.0]
        for i in range(K):
            x, u = X[:, i], U[:, i]
            cost += ca.mtimes([x.T, Q, x]) + ca.mtimes([u.T, R, u])
            acc = alpha * ca.sin(x[0]) + ca.dot(beta, u)
            g.append(X[:, i + 1] - ca.vertcat(x[0] + Ts * x[1], x[1] + Ts * acc))
            lbg += [0.0, 0.0]
            ubg += [0.0, 0.0]
            fn = mg * ca.cos(x[0]) + nu1 * u[1] + nu2 * u[2]
            ft = mg * ca.sin(x[0]) + ca.dot(tu, u)
            ct = ca.cos(x[0])
            rows = [fn + S[0], ft - tg * fn - S[1], -ft - tg * fn - S[1],
                    u[1] - k1 * ct - S[2], -u[1] - k1 * ct - S[2], u[2] - k2 * ct - S[3], -u[2] - k2 * ct - S[3]]
            g += rows
            lbg += [0.0] + [-math.inf] * 6
            ubg += [math.inf] + [0.0] * 6
        for i in range(1, K + 1):
            g += [X[0, i] - S[4], -X[0, i] - S[4]]
            lbg += [-math.inf, -math.inf]
            ubg += [params.theta_limit, params.theta_limit]
        g.append(ca.mtimes([X[:, K].T, P, X[:, K]]) - S[5])
        lbg.append(-math.inf)
        ubg.append(params.delta)
        weights = np.full(ns, params.slack_weight)
        weights[SOFT_FAMILIES.index('terminal_set')] = params.terminal_slack_weight
        cost += ca.dot(ca.DM(weights), S)
        z = ca.vertcat(ca.reshape(X, -1, 1), ca.reshape(U, -1, 1), S)
        self._solver = ca.nlpsol('nmpc', 'ipopt', {'x': z, 'f': cost, 'g': ca.vertcat(*g), 'p': p},
                                 {'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
                                  'ipopt.tol': 1e-9, 'ipopt.max_iter': 500})
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        u_hi = np.array([params.arm_force_limit if params.use_arm_force else 0.0,
                         params.wheel_torque_limit, params.wheel_torque_limit])
        self._u_hi = u_hi
        nx = 2 * (K + 1)
        self._lbz = np.concatenate([np.full(nx, -math.inf), np.tile(-u_hi, K), np.zeros(ns)])
        self._ubz = np.concatenate([np.full(nx, math.inf), np.tile(u_hi, K), np.full(ns, math.inf)])
        self._nx, self._K = nx, K
        self._z0 = np.zeros(nx + 3 * K + ns)
        self.last_safe = (0.0, 0.0, 0.0)

    def step(self, x: np.ndarray, geometry: RoverPipeGeometry) -> MpcCommand:
        """One NMPC step (warm-started from the shifted previous solution)."""
        t0 = time.perf_counter()
        prm = self.params
        alpha, beta = rd.dynamics_coefficients(self.model, geometry)
        cc = rd.constraint_coefficients(self.model, geometry, prm.mu)
        P = terminal_weight(self.model, geometry, prm)
        pv = np.concatenate([[x[0], x[1], alpha], beta, [cc.mg, cc.n_u[1], cc.n_u[2]], cc.t_u,
                             [cc.tan_gamma, cc.k1, cc.k2, P[0, 0], P[0, 1], P[1, 1]]])
        z0 = self._z0
        z0[0:2] = x[0], x[1]
        sol = self._solver(x0=z0, p=pv, lbx=self._lbz, ubx=self._ubz, lbg=self._lbg, ubg=self._ubg)
        stats = self._solver.stats()
        z = np.array(sol['x']).reshape(-1)
        nx, K = self._nx, self._K
        u_all = z[nx:nx + 3 * K].reshape(K, 3)
        s = z[nx + 3 * K:]
        # Shift for the next warm start.
        xs = z[:nx].reshape(K + 1, 2)
        self._z0 = np.concatenate([np.vstack([xs[1:], xs[-1:]]).reshape(-1),
                                   np.vstack([u_all[1:], u_all[-1:]]).reshape(-1), s])
        if not stats['success'] or not np.all(np.isfinite(z)):
            return MpcCommand(u=self.last_safe, status=f"error: ipopt {stats['return_status']}", active=(),
                              softened=(), slack_max=math.nan, solve_time_s=time.perf_counter() - t0,
                              iterations=int(stats['iter_count']), F_n=(math.nan,) * 4,
                              tau_bound=(math.nan, math.nan))
        lo_hi = [float(min(max(v, -h), h)) for v, h in zip(u_all[0], self._u_hi)]
        u0 = (lo_hi[0], lo_hi[1], lo_hi[2])
        truth = rd.evaluate_constraints(cc, float(x[0]), np.array(u0))
        softened = tuple(f for f, sv in zip(SOFT_FAMILIES, s) if sv > prm.active_tol)
        self.last_safe = u0
        return MpcCommand(u=u0, status='softened' if softened else 'ok', active=(), softened=softened,
                          slack_max=float(max(s.max(), 0.0)), solve_time_s=time.perf_counter() - t0,
                          iterations=int(stats['iter_count']),
                          F_n=(truth.F_n1, truth.F_n2, truth.F_n3, truth.F_n4),
                          tau_bound=(truth.tau_bound_1, truth.tau_bound_2))
