"""Robot model (Sec. 4, eq. 3) from the URDF through Pinocchio."""
import math

import numpy as np
import pinocchio as pin
import pytest

from piperack.core import model as rm
from piperack.core.model import REST_CONFIGURATION


@pytest.fixture(scope='module')
def robot():
    m = rm.load_robot_model()
    return m, rm.create_data(m)


def test_model_matches_reference_numbers(robot):
    m, data = robot
    assert m.n == 21
    assert m.joint_names == tuple(f'arm_joint_{i}' for i in range(1, 22))
    assert m.arm_mass == pytest.approx(0.0518 + 0.2540 + 18 * 0.02 + 0.02)  # 0.6858 kg
    assert m.total_mass == pytest.approx(11.30, abs=0.01)
    assert m.rover_mass == pytest.approx(10.61, abs=0.001)
    assert np.allclose(m.rover_com[1:], [0.0, -0.0736], atol=5e-4)
    assert rm.reach(m, data) == pytest.approx(1.1055 + 0.02, abs=1e-4)  # + probe length to the tip
    assert np.allclose(m.effort_limit, 10.0) and np.allclose(m.velocity_limit, 1.57)
    assert m.upper[2] == pytest.approx(1.05) and m.upper[-1] == pytest.approx(1.396)


def test_first_inspection_configuration_matches_reference(robot):
    """The authors' first inspection configuration (docs/ROBOT.md): joint 2 = pi/2 of the rest
    configuration puts the E-E at (0.0529, -0.3467, 0.0320) in S; our probe tip is 0.02 m beyond that
    point along the probe axis."""
    m, data = robot
    q = np.array(REST_CONFIGURATION)
    q[1] = math.pi / 2
    T = rm.ee_pose(m, data, q)
    wrist = T.translation - 0.02 * T.rotation[:, 2]
    assert np.allclose(wrist, [0.0529, -0.3467, 0.0320], atol=5e-4)


def test_mass_matrix_symmetric_positive_definite_and_matches_rnea(robot):
    m, data = robot
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(m.lower, m.upper)
        B = rm.mass_matrix(m, data, q)
        assert np.allclose(B, B.T)
        assert np.linalg.eigvalsh(B).min() > 0
        a = rng.normal(size=m.n)
        # RNEA with zero velocity and gravity off gives B a.
        m.arm.gravity.linear = np.zeros(3)
        assert np.allclose(pin.rnea(m.arm, data.arm, q, np.zeros(m.n), a), B @ a)


def test_nonlinear_effects_equal_rnea_at_zero_acceleration_with_tilted_gravity(robot):
    m, data = robot
    rng = np.random.default_rng(1)
    q, v, roll = rng.uniform(m.lower, m.upper), rng.normal(size=m.n), 0.3
    h = rm.nonlinear_effects(m, data, q, v, roll)
    ref = m.arm.copy()
    ref.gravity.linear = rm.rover_rotation(roll).T @ np.array([0.0, 0.0, -rm.GRAVITY])
    assert np.allclose(h, pin.rnea(ref, ref.createData(), q, v, np.zeros(m.n)))
    g = rm.gravity_torques(m, data, q, roll)
    assert np.allclose(g, rm.nonlinear_effects(m, data, q, np.zeros(m.n), roll))


def test_gravity_of_rolled_rover_equals_full_model(robot):
    """The arm model with gravity rotated into S equals the whole-robot model with the rover rolled."""
    m, data = robot
    full, fdata = m.full, m.full.createData()
    rng = np.random.default_rng(2)
    q_arm, roll = rng.uniform(-1, 1, m.n), -0.2
    qf = pin.neutral(full)
    qf[full.joints[full.getJointId('rover_roll')].idx_q] = roll
    for name, value in zip(m.joint_names, q_arm):
        qf[full.joints[full.getJointId(name)].idx_q] = value
    g_full = pin.computeGeneralizedGravity(full, fdata, qf)
    idx = [full.joints[full.getJointId(n)].idx_v for n in m.joint_names]
    assert np.allclose(g_full[idx], rm.gravity_torques(m, data, q_arm, roll), atol=1e-12)


def test_com_and_jacobians_against_finite_differences(robot):
    m, data = robot
    rng = np.random.default_rng(4)
    q = rng.uniform(-0.8, 0.8, m.n)
    masses, coms = rm.link_coms(m, data, q)
    assert np.allclose(rm.arm_com(m, data, q), masses @ coms / masses.sum())
    expected = (m.rover_mass * m.rover_com + masses @ coms) / m.total_mass
    assert np.allclose(rm.robot_com(m, data, q), expected)
    h = 1e-6
    fd = np.column_stack([(rm.robot_com(m, data, q + h * e) - rm.robot_com(m, data, q - h * e)) / (2 * h)
                          for e in np.eye(m.n)])
    assert np.allclose(rm.robot_com_jacobian(m, data, q), fd, atol=1e-8)
    fd_ee = np.column_stack([pin.log6(rm.ee_pose(m, data, q + h * e) * rm.ee_pose(m, data, q - h * e).inverse()
                                      ).vector / (2 * h) for e in np.eye(m.n)])
    assert np.allclose(rm.spatial_jacobian(m, data, q), fd_ee, atol=1e-6)


def test_arm_configuration_names_joints(robot):
    m, _ = robot
    cfg = rm.ArmConfiguration.from_mapping(m, {'arm_joint_2': 1.5})
    assert cfg['arm_joint_2'] == 1.5 and cfg.values[1] == 1.5 and cfg.values.sum() == 1.5
    with pytest.raises(KeyError, match='arm_joint_99'):
        rm.ArmConfiguration.from_mapping(m, {'arm_joint_99': 0.0})
    with pytest.raises(ValueError, match='expected 21'):
        rm.ArmConfiguration.from_vector(m, np.zeros(3))
