"""The QP layout of the Section-6 MPC (piperack.core.mpc_qp): variables, rows and slots."""
from __future__ import annotations

import pytest

from piperack.core.mpc_qp import BOX_FAMILIES, NU, NX, SOFT_FAMILIES, QpLayout


@pytest.mark.parametrize('K, facets', [(1, 3), (10, 8)])
def test_layout_counts_every_variable_and_row_once(K, facets):
    lay = QpLayout(K, facets)
    assert lay.nz == NX * (K + 1) + NU * K + len(SOFT_FAMILIES)
    # x_0 (2), per step: dynamics (2), boxes (3), support normal (1), cone (2), no-slip (2 x 2);
    # theta bound (2 per step 1..K), terminal facets, one non-negativity row per slack.
    assert lay.n == 2 + K * (2 + len(BOX_FAMILIES) + 1 + 2 + 4) + 2 * K + facets + len(SOFT_FAMILIES)
    assert sorted(lay.isl.values()) == list(range(lay.nz - len(SOFT_FAMILIES), lay.nz))
    assert lay.ix(K) + NX == lay.iu(0) and lay.iu(K) == lay.isl[SOFT_FAMILIES[0]]
    assert len(lay.rows) == len(lay.cols) == len(lay.slots) and len(lay.lo) == len(lay.hi) == lay.n
    assert sum(len(r) for r in lay.family_rows.values()) == lay.n
    assert len(set(zip(lay.rows, lay.cols))) == len(lay.rows)   # no entry written twice


def test_each_soft_row_uses_its_own_familys_slack():
    lay = QpLayout(4, 8)
    slack_of = {col: fam for fam, col in lay.isl.items()}
    for (family, _), rows in lay.family_rows.items():
        for r in rows:
            slacks = {slack_of[c] for rr, c in zip(lay.rows, lay.cols) if rr == r and c in slack_of}
            expected = {family.removeprefix('slack_')} if family.removeprefix('slack_') in SOFT_FAMILIES else set()
            assert slacks == expected, (family, r)
