"""Eqs. (1)-(2): product of exponentials and the iterative spatial Jacobian against Pinocchio."""
import numpy as np
import pinocchio as pin
import pytest

from piperack.core import model as rm
from piperack.core import screw


@pytest.fixture(scope='module')
def robot():
    m = rm.load_robot_model()
    return m, rm.create_data(m), screw.screw_chain(m)


def random_configurations(m, count, seed=7):
    rng = np.random.default_rng(seed)
    return rng.uniform(m.lower, m.upper, size=(count, m.n))


def test_poe_matches_pinocchio_forward_kinematics(robot):
    m, data, chain = robot
    worst = 0.0
    for q in random_configurations(m, 1000):
        T_poe = screw.product_of_exponentials(chain, q)
        T_pin = rm.ee_pose(m, data, q)
        worst = max(worst, np.abs(T_poe.homogeneous - T_pin.homogeneous).max())
    assert worst < 1e-9


def test_spatial_and_body_jacobians_match_pinocchio(robot):
    m, data, chain = robot
    worst = 0.0
    for q in random_configurations(m, 1000, seed=11):
        Js = screw.spatial_jacobian_poe(chain, q)
        Jb = screw.body_jacobian_poe(chain, q)
        worst = max(worst, np.abs(Js - rm.spatial_jacobian(m, data, q)).max(),
                    np.abs(Jb - rm.body_jacobian(m, data, q)).max())
    assert worst < 1e-9


def test_screw_axes_are_unit_revolute_screws(robot):
    m, _, chain = robot
    assert chain.screws.shape == (m.n, 6)
    w = chain.screws[:, 3:]
    assert np.allclose(np.linalg.norm(w, axis=1), 1.0)
    # [v; w] of a revolute joint: v = -w x b, so v is orthogonal to w.
    assert np.allclose(np.einsum('ij,ij->i', chain.screws[:, :3], w), 0.0, atol=1e-12)
    # The authors' joint axes (docs/ROBOT.md): turret about z, tilt about x, modules about z, wrist about y (at home).
    assert np.allclose(w[0], [0, 0, 1]) and np.allclose(w[1], [1, 0, 0])
    assert np.allclose(w[2:-1], [0, 0, 1]) and np.allclose(w[-1], [0, 1, 0])


def test_spatial_jacobian_differentiates_the_poe(robot):
    """Independent of Pinocchio: (d/dt T) T^-1 equals [J^s q'] numerically."""
    m, _, chain = robot
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.5, 0.5, m.n)
    dq = rng.normal(size=m.n)
    h = 1e-6
    T1 = screw.product_of_exponentials(chain, q + h * dq)
    T0 = screw.product_of_exponentials(chain, q - h * dq)
    T = screw.product_of_exponentials(chain, q)
    twist = pin.log6(T1 * T.inverse()).vector - pin.log6(T0 * T.inverse()).vector
    assert np.allclose(twist / (2 * h), screw.spatial_jacobian_poe(chain, q) @ dq, atol=1e-6)
