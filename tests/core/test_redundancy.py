"""Weighted pseudo-inverse, null-space projectors and the augmented Jacobian (Sec. 7.2, eqs. 15, 17)."""
import numpy as np
import pytest

from piperack.core import model as rm
from piperack.core.redundancy import (augmented_jacobian, damped_task_inverse, null_space_projector,
                                      solve_in_null_space, weighted_pseudo_inverse)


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
