"""Weighted pseudo-inverse, null-space projectors and the augmented Jacobian (Sec. 7.2, eqs. 15, 17)."""
import numpy as np
import pytest

from piperack.core import model as rm
from piperack.core.redundancy import (
    augmented_jacobian,
    damped_task_inverse,
    null_space_projector,
    solve_in_null_space,
    weighted_pseudo_inverse,
)


@pytest.fixture(scope='module')
def arm_matrices():
    m = rm.load_robot_model()
    d = rm.create_data(m)
    q = np.random.default_rng(3).uniform(-0.8, 0.8, m.n)
    J = rm.body_jacobian(m, d, q)
    B = rm.mass_matrix(m, d, q)
    return J, B, np.linalg.inv(B)


def test_weighted_inverse_is_a_dynamically_consistent_right_inverse(arm_matrices):
    J, B, Bi = arm_matrices
    Jp = weighted_pseudo_inverse(J, Bi)
    N = null_space_projector(J, Jp)
    assert np.allclose(J @ Jp, np.eye(6), atol=1e-9)
    assert np.abs(J @ N).max() < 1e-9
    assert np.allclose(N @ N, N, atol=1e-8)
    assert np.allclose(N @ Bi, Bi @ N.T, atol=1e-6 * np.abs(Bi).max())


def test_damping_is_off_for_a_well_conditioned_task_and_on_near_a_singularity(arm_matrices):
    J, B, Bi = arm_matrices
    exact = damped_task_inverse(J, Bi, eps=1e-4, max_damping=1e-3)
    assert exact.damping == 0.0
    assert np.allclose(exact.pinv, weighted_pseudo_inverse(J, Bi), rtol=1e-8, atol=1e-10)
    singular = np.vstack([J[:5], J[4]])          # two equal rows: rank 5
    damped = damped_task_inverse(singular, Bi, eps=0.05, max_damping=1e-3)
    assert damped.damping == pytest.approx(1e-3, rel=1e-3)
    assert damped.condition > 1e6
    assert np.all(np.isfinite(damped.pinv))
    # the well-conditioned directions are still solved exactly
    assert np.allclose(singular[:4] @ damped.pinv[:, :4], np.eye(4), atol=1e-6)


def test_secondary_task_is_solved_without_disturbing_the_primary(arm_matrices):
    J, B, Bi = arm_matrices
    rng = np.random.default_rng(5)
    Jp = weighted_pseudo_inverse(J, Bi)
    N = null_space_projector(J, Jp)
    A = rng.normal(size=(2, J.shape[1]))
    ddq_above = Jp @ rng.normal(size=6)
    target = rng.normal(size=2)
    sec = solve_in_null_space(A, target, ddq_above, N, Bi, eps=1e-6, max_damping=1e-9)
    assert np.abs(J @ sec.ddq).max() < 1e-9 * max(1.0, np.abs(sec.ddq).max())
    assert np.allclose(A @ (ddq_above + sec.ddq), target, atol=1e-6)
    # a third level in the null space of the augmented Jacobian disturbs neither level
    Jaug = augmented_jacobian(J, A)
    Naug = null_space_projector(Jaug, weighted_pseudo_inverse(Jaug, Bi))
    u = Naug @ rng.normal(size=J.shape[1])
    assert np.abs(J @ u).max() < 1e-9 and np.abs(A @ u).max() < 1e-9


def reference_damped_inverse(J, Bi, eps, max_damping):
    """The module docstring's formulas, written out with numpy.linalg.eigh."""
    M = J @ Bi @ J.T
    s, V = np.linalg.eigh(M)
    s = np.maximum(s, 0.0)
    sigma = np.sqrt(s)
    mu2 = np.where(sigma < eps, max_damping * (1.0 - (sigma / eps) ** 2), 0.0) if eps > 0.0 else np.zeros_like(s)
    Lam = V @ np.diag(1.0 / (s + mu2)) @ V.T
    return Lam, Bi @ J.T @ Lam, sigma[-1] / sigma[0] if sigma[0] > 0.0 else np.inf, mu2.max()


@pytest.mark.parametrize('rows, eps', [(6, 1e-4), (6, 0.05), (7, 0.05), (1, 1e-3), (1, 10.0), (3, 0.0)])
def test_damped_inverse_equals_the_plain_formulas(arm_matrices, rows, eps):
    """The LAPACK-direct eigensolver, the undamped shortcut and the scalar path give the plain
    formulas' Lambda, J#, condition and damping (damped and undamped tasks, 1 to 7 rows)."""
    J, B, Bi = arm_matrices
    rng = np.random.default_rng(rows)
    A = np.vstack([J, rng.normal(size=(1, J.shape[1]))])[:rows] if rows != 1 else rng.normal(size=(1, J.shape[1]))
    Lam, pinv, cond, damping = reference_damped_inverse(A, Bi, eps, 1e-3)
    got = damped_task_inverse(A, Bi, eps, 1e-3)
    # to 1e-9 of the largest entry: the rounding of a task inverse grows with its conditioning
    assert np.allclose(got.Lambda, Lam, rtol=0.0, atol=1e-9 * np.abs(Lam).max())
    assert np.allclose(got.pinv, pinv, rtol=0.0, atol=1e-9 * np.abs(pinv).max())
    assert got.condition == pytest.approx(cond, rel=1e-9)
    assert got.damping == pytest.approx(damping, rel=1e-12, abs=1e-300)


def test_secondary_task_equals_the_plain_formula(arm_matrices):
    """solve_in_null_space = N B^-1 A-bar^T Lambda-bar (task_acc - A q''_above), A-bar = A N."""
    J, B, Bi = arm_matrices
    rng = np.random.default_rng(8)
    N = null_space_projector(J, weighted_pseudo_inverse(J, Bi))
    for rows in (1, 2):
        A, target, above = rng.normal(size=(rows, J.shape[1])), rng.normal(size=rows), rng.normal(size=J.shape[1])
        Lam, _, _, damping = reference_damped_inverse(A @ N, Bi, 1e-3, 1e-6)
        expect = N @ Bi @ (A @ N).T @ Lam @ (target - A @ above)
        got = solve_in_null_space(A, target, above, N, Bi, 1e-3, 1e-6)
        assert np.allclose(got.ddq, expect, rtol=0.0, atol=1e-9 * np.abs(expect).max())
        assert got.damping == damping


def test_a_zero_row_without_damping_is_reported_singular_not_raised():
    # eps = 0 is allowed (no damping band): a zero one-row task then has no inverse; like a pseudo-
    # inverse it gets 0 (the task cannot act), never a NaN, and the condition number says why.
    task = damped_task_inverse(np.zeros((1, 4)), np.eye(4), 0.0, 0.0)
    assert np.isinf(task.condition) and task.damping == 0.0
    assert np.all(task.pinv == 0.0) and np.all(task.Lambda == 0.0)
