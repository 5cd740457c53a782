"""The QP of the Section-6 linear MPC (eqs. 7-10): its variables, rows and per-step coefficient slots.

The QP over z = [x_0..x_K, u_0..u_{K-1}, s] is

  min  sum_{i<K} x_i'Q x_i + u_i'R u_i + sigma x_K'P x_K + rho . s
  s.t. x_0 = x_bar,  x_{i+1} = A x_i + B u_i + c            (10)
       u_i in U                                            (9), hard
       F_n1 >= -s_n,  |F_t| - tan(gamma_s) F_n <= s_c          (7), i = 0..K-1
       |tau_wj| - tau_bound_j(theta_i) <= s_j                 (8)
       |theta_i| <= theta_max + s_theta, i = 1..K               (9)
       C_k L_P' x_K <= sqrt(delta) cos(pi/N) + s_T              terminal polygon inside x'Px <= delta
       s >= 0

One slack per constraint family, shared over the horizon.  The structure is fixed: every matrix entry
and bound is a named slot, one per-step coefficient, which :class:`piperack.core.mpc.MpcController`
fills every step and gathers into OSQP's arrays by precomputed index maps.
"""
from __future__ import annotations

# Sizes of the state x = [theta, theta_dot] and of the input u = [F_p, tau_w1, tau_w2].
NX, NU = 2, 3

# Constraint families: the names of MpcCommand.active / .softened.  The first six are softened by slack.
SOFT_FAMILIES = ('support_normal', 'support_cone', 'no_slip_1', 'no_slip_2', 'theta_bound', 'terminal_set')
BOX_FAMILIES = ('F_p_bound', 'tau_w1_bound', 'tau_w2_bound')


class QpLayout:
    """Fixed QP structure over z = [x_0..x_K, u_0..u_{K-1}, s].

    Triplets (row, col, slot) of the constraint matrix and a bound slot per row; a slot names one
    per-step coefficient.
    """

    def __init__(self, K: int, facets: int) -> None:
        self.K = K
        self.nz = NX * (K + 1) + NU * K + len(SOFT_FAMILIES)
        self.isl = {f: NX * (K + 1) + NU * K + j for j, f in enumerate(SOFT_FAMILIES)}
        self.rows: list[int] = []
        self.cols: list[int] = []
        self.slots: list[int] = []
        self.lo: list[int] = []
        self.hi: list[int] = []
        self.family_rows: dict[tuple[str, int], list[int]] = {}
        self.slot_names: dict[str, int] = {}
        self.n = 0
        self._build(facets)

    def ix(self, i: int) -> int:
        """Index of x_i in z."""
        return NX * i

    def iu(self, i: int) -> int:
        """Index of u_i in z."""
        return NX * (self.K + 1) + NU * i

    def slot(self, name: str) -> int:
        """The index of the per-step coefficient ``name`` (a new slot at its first use)."""
        return self.slot_names.setdefault(name, len(self.slot_names))

    def row(self, family: str, step: int, entries: list[tuple[int, str]], lo: str, hi: str) -> None:
        """Append one constraint row: ``entries`` (column, coefficient slot), bound slots ``lo`` and ``hi``."""
        r = self.n
        self.n += 1
        for col, name in entries:
            self.rows.append(r)
            self.cols.append(col)
            self.slots.append(self.slot(name))
        self.lo.append(self.slot(lo))
        self.hi.append(self.slot(hi))
        self.family_rows.setdefault((family, step), []).append(r)

    def _build(self, facets: int) -> None:
        K, ix, iu, isl = self.K, self.ix, self.iu, self.isl
        for name in ('one', 'minus_one', '-inf', '+inf', 'zero'):
            self.slot(name)
        self.row('x0', 0, [(ix(0), 'one')], 'theta_bar', 'theta_bar')
        self.row('x0', 0, [(ix(0) + 1, 'one')], 'omega_bar', 'omega_bar')
        for i in range(K):
            self.row('dyn', i, [(ix(i + 1), 'one'), (ix(i), 'minus_one'), (ix(i) + 1, 'minus_Ts')], 'zero', 'zero')
            self.row('dyn', i, [(ix(i + 1) + 1, 'one'), (ix(i), 'a21'), (ix(i) + 1, 'minus_one')]
                     + [(iu(i) + j, f'b{j}') for j in range(NU)], 'c2', 'c2')
            for j, fam in enumerate(BOX_FAMILIES):
                self.row(fam, i, [(iu(i) + j, 'one')], f'u_lo{j}', f'u_hi{j}')
            self.row('support_normal', i, [(ix(i), 'n_th')] + [(iu(i) + j, f'n_u{j}') for j in (1, 2)]
                     + [(isl['support_normal'], 'one')], 'n_lo', '+inf')
            for sgn in ('p', 'm'):
                self.row('support_cone', i, [(ix(i), f'c{sgn}_th')]
                         + [(iu(i) + j, f'c{sgn}_u{j}') for j in range(NU)]
                         + [(isl['support_cone'], 'minus_one')], '-inf', f'c{sgn}_hi')
            for w, fam in ((1, 'no_slip_1'), (2, 'no_slip_2')):
                for unit in ('one', 'minus_one'):
                    self.row(fam, i, [(iu(i) + w, unit), (ix(i), f'k{w}_th'), (isl[fam], 'minus_one')],
                             '-inf', f'k{w}_hi')
        for i in range(1, K + 1):
            for unit in ('one', 'minus_one'):
                self.row('theta_bound', i, [(ix(i), unit), (isl['theta_bound'], 'minus_one')], '-inf', 'theta_max')
        for k in range(facets):
            self.row('terminal_set', K, [(ix(K), f'T{k}_0'), (ix(K) + 1, f'T{k}_1'),
                                         (isl['terminal_set'], 'minus_one')], '-inf', 'T_hi')
        for f in SOFT_FAMILIES:
            self.row(f'slack_{f}', 0, [(isl[f], 'one')], 'zero', '+inf')
