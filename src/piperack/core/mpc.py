"""Linear MPC stabilizer of Section 6 (eqs. 6-10), solved by OSQP.

At every step the model (6) and the constraints (7), (8) are linearised at (x_bar, u_bar) = (measured
state, previous optimal input) as in (10); because (6), (7), (8) are affine in u, only the theta
dependence is linearised and u_bar drops out.  The QP is :mod:`piperack.core.mpc_qp`'s.

P solves the DARE of the linearisation at theta = 0 (the equilibrium the terminal set surrounds); it is
recomputed, and written into the QP in place, only when the geometry changes it.  One slack per
constraint family, shared over the horizon, with a linear weight rho: an exact (l_inf) penalty, so the
solution is the hard-constrained one whenever that is feasible, and a command exists otherwise.

The QP is set up once; every step only the values of A (fixed sparsity), l and u change, gathered from
a small vector of per-step coefficients by precomputed index maps, and the solver is warm-started from
the previous solution shifted by one step.  docs/MPC.md has the derivations and decisions.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp

from piperack.core import rover_dynamics as rd
from piperack.core.geometry import RoverPipeGeometry
from piperack.core.mpc_params import MpcParams
from piperack.core.mpc_qp import BOX_FAMILIES, NU, NX, SOFT_FAMILIES, QpLayout
from piperack.core.rover_dynamics import RoverModel

INF = math.inf


@dataclass(frozen=True)
class MpcCommand:
    """One control step's result.  u = (F_p [N], tau_w1 [N m], tau_w2 [N m]).

    status: 'ok', 'softened' (some slack > 0; see ``softened``), or 'error: ...' (u is then the last
    safe command).  F_n1..F_n4 and the tau bounds are (7), (8) evaluated exactly at (x, u).
    disturbance: the observer's estimate d of the unmodelled moment about the pipe axis [N m] used in
    this step's prediction (0 with the observer off).
    """

    u: tuple[float, float, float]
    status: str
    active: tuple[str, ...]
    softened: tuple[str, ...]
    slack_max: float
    solve_time_s: float
    iterations: int
    F_n: tuple[float, float, float, float]
    tau_bound: tuple[float, float]
    disturbance: float = 0.0

    @property
    def ok(self) -> bool:
        """False for a fallback step (u is the last safe command)."""
        return not self.status.startswith('error')

    @property
    def status_code(self) -> float:
        """The status as /mpc/status carries it: 0 ok, 1 softened, 2 fallback (docs/INTERFACES.md)."""
        return {'ok': 0.0, 'softened': 1.0}.get(self.status, 2.0)


def terminal_weight(model: RoverModel, geo: RoverPipeGeometry, params: MpcParams) -> np.ndarray:
    """P of the terminal cost sigma x'Px and of the terminal set x'Px <= delta.

    The DARE solution of (6) linearised at theta = 0 with the inputs the controller may use (F_p only if
    ``use_arm_force``).
    """
    A, B = rd.jacobians(model, geo, np.zeros(2), params.sample_time)
    cols = [0, 1, 2] if params.use_arm_force else [1, 2]
    return scipy.linalg.solve_discrete_are(A, B[:, cols], np.diag(params.q_diag),
                                           np.diag(np.asarray(params.r_diag)[cols]))


# Relative change of alpha or beta that re-solves the terminal DARE and updates P in OSQP (which
# refactorises).  While the arm moves they change at every step: at 1e-6 the refresh was half of the
# Case-2 MPC step (1.4 -> 0.7 ms median, docs/PERFORMANCE.md) with the scenario metrics unchanged at 1e-3.
TERMINAL_REFRESH_REL = 1.0e-3


def offset_free_target(beta: tuple[float, float, float], d_acc: float, r: np.ndarray, u_hi: np.ndarray
                       ) -> np.ndarray:
    """u_s = argmin u'Ru s.t. beta.u = -d_acc, |u| <= u_hi: the target of the offset-free MPC.

    The input that holds x = 0 against the disturbance d (d_acc = d / I [rad/s^2]; docs/MPC.md, "Target
    within the bounds").  ``u_hi`` are the target's bounds: (9) with the wheels limited to
    ``target_wheel_share`` of theirs, 0 for an input the controller may not use.  Without bounds the
    target of a disturbance beyond the wheels' authority asks for wheel torques they cannot give and the
    QP weighs F_p against that unreachable target instead of the held state; without the share the wheels
    hold the target at their limit with nothing left for the feedback.  Exact for a diagonal R and one
    equality: an input whose share leaves its box is fixed at the bound and the rest re-shared.  If even
    every bound cannot hold d the target is the bounds (the QP's slacks then say so).
    """
    b = np.asarray(beta, dtype=float) * (np.asarray(u_hi) > 0.0)
    u = np.zeros(len(b))
    free = b != 0.0
    for _ in range(len(b)):
        w = np.where(free, b / r, 0.0)
        den = float(b @ w)
        if den <= 0.0:
            break
        u[free] = ((-d_acc - float(b[~free] @ u[~free])) * w / den)[free]
        over = free & (np.abs(u) > u_hi)
        if not over.any():
            break
        u[over] = np.clip(u[over], -u_hi[over], u_hi[over])
        free &= ~over
    return u


class MpcController:
    """The Section-6 linear MPC.

    ``rover_model`` is the robot's true model; the controller uses it in ``params.model_form`` with every
    mass scaled by ``params.mass_scale``.
    """

    def __init__(self, params: MpcParams, rover_model: RoverModel) -> None:
        self.params = params
        self.model = rover_model.with_form(params.model_form, params.mass_scale)
        K, Ts = params.horizon, params.sample_time
        lay = QpLayout(K, params.terminal_facets)
        self._lay = lay
        s = lay.slot_names
        self._s = s
        v = self._v = np.zeros(len(s))
        v[s['one']], v[s['minus_one']], v[s['-inf']], v[s['+inf']] = 1.0, -1.0, -INF, INF
        v[s['minus_Ts']] = -Ts
        v[s['theta_max']] = params.theta_limit
        self._set_input_bounds(params)
        ang = 2.0 * math.pi / params.terminal_facets * np.arange(params.terminal_facets)
        self._facets = np.column_stack([np.cos(ang), np.sin(ang)])
        v[s['T_hi']] = math.sqrt(params.delta) * math.cos(math.pi / params.terminal_facets)

        pattern = sp.coo_matrix((np.arange(1, len(lay.rows) + 1, dtype=float), (lay.rows, lay.cols)),
                                shape=(lay.n, lay.nz)).tocsc()
        self._A = pattern
        self._a_gather = np.asarray(lay.slots)[pattern.data.astype(int) - 1]
        self._l_gather = np.asarray(lay.lo)
        self._u_gather = np.asarray(lay.hi)
        self._Ax = np.empty(pattern.nnz)
        self._l = np.empty(lay.n)
        self._uq = np.empty(lay.n)

        # Cost, upper triangle with a fixed pattern (the terminal 2x2 block dense).
        diag = np.zeros(lay.nz)
        for i in range(K):
            diag[lay.ix(i):lay.ix(i) + NX] = params.q_diag
            diag[lay.iu(i):lay.iu(i) + NU] = params.r_diag
        Pfull = sp.diags(diag).tolil()
        t = lay.ix(K)
        Pfull[t, t], Pfull[t, t + 1], Pfull[t + 1, t + 1] = 1.0, 1.0, 1.0
        self._P = sp.triu(Pfull.tocsc(), format='csc')
        self._P.sort_indices()
        self._Px = 2.0 * self._P.data  # OSQP minimises 1/2 z'Pz + q'z
        self._P_idx = [self._index(self._P, t, t), self._index(self._P, t, t + 1),
                       self._index(self._P, t + 1, t + 1)]
        self._q = np.zeros(lay.nz)
        for f in SOFT_FAMILIES:
            self._q[lay.isl[f]] = params.slack_weight
        self._q[lay.isl['terminal_set']] = params.terminal_slack_weight

        self._x_shift, self._y_shift = self._shift_maps()
        self._u_slice = slice(lay.iu(0), lay.iu(0) + NU)
        self._sl_slice = slice(lay.isl[SOFT_FAMILIES[0]], lay.nz)
        self._solver: osqp.OSQP | None = None
        self._terminal_key: tuple[float, ...] | None = None
        self._P_terminal = np.eye(2)
        self._z_prev: np.ndarray | None = None
        self._y_prev: np.ndarray | None = None
        self.last_safe = (0.0, 0.0, 0.0)
        self._r = np.asarray(params.r_diag, dtype=float)
        self._q_u = self._q[lay.iu(0):lay.iu(K)].reshape(K, NU)   # view: the -2 R u_s of the shifted cost
        self._d = 0.0
        # (theta, theta_dot, alpha, beta, u, L) of the previous step: the observer's prediction from it
        self._prev: tuple[float, float, float, tuple[float, ...], tuple[float, ...], float] | None = None
        self._statuses_ok = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)

    def _set_input_bounds(self, params: MpcParams) -> None:
        """The input box of eq. (9) (u1 = F_p, tau_1, tau_2) and the offset-free target's share of it."""
        s, v = self._s, self._v
        self._u_hi = np.array([params.arm_force_limit if params.use_arm_force else 0.0,
                               params.wheel_torque_limit, params.wheel_torque_limit])
        self._u_target_hi = self._u_hi * np.array([1.0, params.target_wheel_share, params.target_wheel_share])
        for j in range(NU):
            v[s[f'u_lo{j}']], v[s[f'u_hi{j}']] = -self._u_hi[j], self._u_hi[j]

    LIVE_FIELDS = frozenset({'wheel_torque_limit', 'disturbance_filter', 'theta_filter'})

    def retune(self, params: MpcParams) -> None:
        """New parameters from the next step on (the live parameters, piperack.core.parameters).

        Only :data:`LIVE_FIELDS` may differ: the horizon, the weights and the model shape the QP and
        its terminal ingredients, built once.  The wheel bound is a bound of the QP (eq. 9), so the
        warm start stays valid.
        """
        changed = {f for f in self.LIVE_FIELDS if getattr(params, f) != getattr(self.params, f)}
        if dataclasses.replace(params, **{f: getattr(self.params, f) for f in self.LIVE_FIELDS}) != self.params:
            raise ValueError(f'only {", ".join(sorted(self.LIVE_FIELDS))} may change while the MPC runs')
        params.validate()
        self.params = params
        if 'wheel_torque_limit' in changed:
            self._set_input_bounds(params)

    @staticmethod
    def _index(M: sp.csc_matrix, r: int, c: int) -> int:
        lo, hi = M.indptr[c], M.indptr[c + 1]
        return int(lo + np.nonzero(M.indices[lo:hi] == r)[0][0])

    def _shift_maps(self) -> tuple[np.ndarray, np.ndarray]:
        # Warm start: x_i <- x_{i+1}, u_i <- u_{i+1} (last repeated), slacks kept; duals of the rows of
        # step i take those of step i + 1.
        lay, K = self._lay, self._lay.K
        xs = np.arange(lay.nz)
        for i in range(K + 1):
            src = lay.ix(min(i + 1, K))
            xs[lay.ix(i):lay.ix(i) + NX] = np.arange(src, src + NX)
        for i in range(K):
            src = lay.iu(min(i + 1, K - 1))
            xs[lay.iu(i):lay.iu(i) + NU] = np.arange(src, src + NU)
        ys = np.arange(lay.n)
        for (fam, step), rows in lay.family_rows.items():
            nxt = lay.family_rows.get((fam, step + 1))
            if nxt is not None:
                ys[rows] = nxt
        return xs, ys

    def _setup(self) -> osqp.OSQP:
        # Set up once, at the first step, so that OSQP's scaling is computed from real coefficients.
        # Every entry of the pattern is kept even if it is zero now: later steps update all of them.
        A = sp.csc_matrix((self._Ax.copy(), self._A.indices, self._A.indptr), shape=self._A.shape)
        P = sp.csc_matrix((self._Px.copy(), self._P.indices, self._P.indptr), shape=self._P.shape)
        solver = osqp.OSQP()
        p = self.params
        solver.setup(P, self._q, A, self._l.copy(), self._uq.copy(), eps_abs=p.eps_abs, eps_rel=p.eps_rel,
                     max_iter=p.max_iter, polishing=True, check_termination=5, warm_starting=True,
                     verbose=False)
        return solver

    def _refresh_terminal(self, alpha: float, beta: tuple[float, float, float], geo: RoverPipeGeometry) -> None:
        key = (alpha,) + beta
        old = self._terminal_key
        if old is not None and all(abs(a - b) <= TERMINAL_REFRESH_REL * abs(b) for a, b in zip(key, old)):
            return
        self._terminal_key = key
        P = terminal_weight(self.model, geo, self.params)
        self._P_terminal = P
        sigma = self.params.sigma
        self._Px[self._P_idx[0]] = 2.0 * sigma * P[0, 0]
        self._Px[self._P_idx[1]] = 2.0 * sigma * P[0, 1]
        self._Px[self._P_idx[2]] = 2.0 * sigma * P[1, 1]
        if self._solver is not None:
            self._solver.update(Px=self._Px)
        T = self._facets @ np.linalg.cholesky(P).T  # rows C_k L_P'
        v, s = self._v, self._s
        for k in range(T.shape[0]):
            v[s[f'T{k}_0']], v[s[f'T{k}_1']] = T[k, 0], T[k, 1]

    def step(self, x: np.ndarray, geometry: RoverPipeGeometry) -> MpcCommand:
        """One control step from the measured state x = [theta, theta_dot] and the current geometry.

        Never raises: non-finite input or a solver failure return the last safe command with an
        'error: ...' status.
        """
        t0 = time.perf_counter()
        try:
            th, om = float(x[0]), float(x[1])
            if not (math.isfinite(th) and math.isfinite(om) and math.isfinite(geometry.L)
                    and math.isfinite(geometry.theta_s_dx) and math.isfinite(geometry.theta_s_sx)
                    and math.isfinite(geometry.gamma_s) and geometry.L > 0.0):
                return self._fail('error: non-finite input', t0)
            return self._solve(th, om, geometry, t0)
        except Exception as exc:  # the control step must always answer; the error travels in the status
            return self._fail(f'error: {type(exc).__name__}: {exc}', t0)

    def _fail(self, status: str, t0: float) -> MpcCommand:
        nan = math.nan
        self._prev = None   # the applied command is not this step's optimum: skip one observer update
        return MpcCommand(u=self.last_safe, status=status, active=(), softened=(), slack_max=nan,
                          solve_time_s=time.perf_counter() - t0, iterations=0,
                          F_n=(nan, nan, nan, nan), tau_bound=(nan, nan), disturbance=self._d)

    @property
    def disturbance(self) -> float:
        """The current estimate d of the unmodelled moment about the pipe axis [N m]."""
        return self._d

    def _observe(self, om: float) -> None:
        """Disturbance observer of the offset-free MPC (docs/MPC.md).

        The one-step prediction error of theta_dot under (6) plus the current d, d_raw = I ((om -
        om_prev) / Ts - alpha sin(th_prev) - beta.u_prev), I = L / beta_0 the model's inertia about the
        pipe axis, low-passed d <- d + c (d_raw - d).  Only theta_dot enters the innovation: theta's
        noise reaches d through alpha sin(th_prev) alone, attenuated by the filter.
        """
        c = self.params.disturbance_filter
        if c <= 0.0 or self._prev is None:
            return
        th0, om0, alpha, beta, u, L = self._prev
        acc = (om - om0) / self.params.sample_time - alpha * math.sin(th0) - (
            beta[0] * u[0] + beta[1] * u[1] + beta[2] * u[2])
        self._d += c * (acc * L / beta[0] - self._d)

    def _estimate_theta(self, th: float, om: float) -> float:
        """Estimate theta: the observer's, from the measured theta and theta_dot.

        The previous estimate advanced by the measured theta_dot (trapezoidal), corrected toward the
        measured theta with gain c = ``theta_filter`` (1: the measurement itself).  theta_dot carries the
        motion without lag; theta's white noise is attenuated to sqrt(c / (2 - c)) of its sigma.
        """
        c = self.params.theta_filter
        if c >= 1.0 or self._prev is None:
            return th
        th0, om0 = self._prev[0], self._prev[1]
        pred = th0 + 0.5 * self.params.sample_time * (om0 + om)
        return pred + c * (th - pred)

    def _steady_input(self, beta: tuple[float, float, float], d_acc: float) -> np.ndarray:
        return offset_free_target(beta, d_acc, self._r, self._u_target_hi)

    def _solve(self, th: float, om: float, geo: RoverPipeGeometry, t0: float) -> MpcCommand:
        p, model = self.params, self.model
        Ts = p.sample_time
        th = self._estimate_theta(th, om)
        self._observe(om)
        alpha, beta = rd.dynamics_coefficients(model, geo)
        self._refresh_terminal(alpha, beta, geo)
        d_acc = self._d * beta[0] / geo.L   # d / I
        cc = rd.constraint_coefficients(model, geo, p.mu)
        v, s = self._v, self._s
        ct, st = math.cos(th), math.sin(th)
        v[s['theta_bar']], v[s['omega_bar']] = th, om
        # (10): x_{i+1} = A x_i + B u_i + c, with A, B, c at x_bar.
        v[s['a21']] = -Ts * alpha * ct
        v[s['b0']], v[s['b1']], v[s['b2']] = -Ts * beta[0], -Ts * beta[1], -Ts * beta[2]
        v[s['c2']] = Ts * (alpha * (st - ct * th) + d_acc)
        # (7a) F_n = mg cos(th) + n_u.u, linearised:  -mg sin(th_bar) th_i + n_u.u_i + s_n >= -mg (cos + sin th_bar)
        mg, tg = cc.mg, cc.tan_gamma
        v[s['n_th']] = -mg * st
        v[s['n_u1']], v[s['n_u2']] = cc.n_u[1], cc.n_u[2]
        v[s['n_lo']] = -mg * (ct + st * th)
        # (7b) +-F_t - tan(g) F_n <= s_c:  g0 = +-mg sin - tan(g) mg cos,  g0' = +-mg cos + tan(g) mg sin
        for sgn, e in (('p', 1.0), ('m', -1.0)):
            g0 = e * mg * st - tg * mg * ct
            d0 = e * mg * ct + tg * mg * st
            v[s[f'c{sgn}_th']] = d0
            for j in range(NU):
                v[s[f'c{sgn}_u{j}']] = e * cc.t_u[j] - tg * cc.n_u[j]
            v[s[f'c{sgn}_hi']] = -g0 + d0 * th
        # (8) +-tau_j - k_j cos(th) <= s_j, linearised in th
        for w, k in ((1, cc.k1), (2, cc.k2)):
            v[s[f'k{w}_th']] = k * st
            v[s[f'k{w}_hi']] = k * (ct + st * th)
        np.take(v, self._a_gather, out=self._Ax)
        np.take(v, self._l_gather, out=self._l)
        np.take(v, self._u_gather, out=self._uq)
        solver = self._solver
        if p.disturbance_filter > 0.0:
            # Cost on u_i - u_s: (u - u_s)'R(u - u_s) = u'Ru - 2 u_s'R u + const.
            self._q_u[:] = -2.0 * self._r * self._steady_input(beta, d_acc)
        if solver is None:
            solver = self._solver = self._setup()
        else:
            solver.update(Ax=self._Ax, l=self._l, u=self._uq)
            if p.disturbance_filter > 0.0:
                solver.update(q=self._q)
        if self._z_prev is not None and self._y_prev is not None:
            solver.warm_start(x=self._z_prev[self._x_shift], y=self._y_prev[self._y_shift])
        res = solver.solve(raise_error=False)
        info = res.info
        if info.status_val not in self._statuses_ok or res.x is None or not np.all(np.isfinite(res.x)):
            self._z_prev = None
            return self._fail(f'error: solver {info.status}', t0)
        self._z_prev, self._y_prev = res.x, res.y
        u_qp = res.x[self._u_slice]
        # The QP meets (8), (9) at step 0 to OSQP's tolerance; clip u_0 onto them exactly.
        b1, b2 = max(cc.k1 * ct, 0.0), max(cc.k2 * ct, 0.0)
        hi0 = float(self._u_hi[0])
        hi1, hi2 = min(float(self._u_hi[1]), b1), min(float(self._u_hi[2]), b2)
        u0 = (min(max(float(u_qp[0]), -hi0), hi0), min(max(float(u_qp[1]), -hi1), hi1),
              min(max(float(u_qp[2]), -hi2), hi2))
        fn = mg * ct + cc.n_u[1] * u0[1] + cc.n_u[2] * u0[2]
        ft = mg * st + cc.t_u[0] * u0[0] + cc.t_u[1] * u0[1] + cc.t_u[2] * u0[2]
        F = (fn, abs(ft) - tg * fn, abs(u0[1]) - b1, abs(u0[2]) - b2)
        slacks = res.x[self._sl_slice]
        tol = p.active_tol
        softened = tuple(f for f, sv in zip(SOFT_FAMILIES, slacks) if sv > tol)
        active = tuple(f for f, uj, hj in zip(BOX_FAMILIES, u0, self._u_hi) if hj > 0.0 and abs(uj) >= hj - tol)
        active += tuple(f for f, val in zip(SOFT_FAMILIES[:4], (-F[0], F[1], F[2], F[3])) if val >= -tol)
        self.last_safe = u0
        self._prev = (th, om, alpha, beta, u0, geo.L)
        return MpcCommand(u=u0, status='softened' if softened else 'ok', active=active, softened=softened,
                          slack_max=float(max(slacks.max(), 0.0)), solve_time_s=time.perf_counter() - t0,
                          iterations=int(info.iter), F_n=F, tau_bound=(b1, b2), disturbance=self._d)

