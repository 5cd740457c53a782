"""(IM-1)-(IM-2): the CoM-angle rate of internal arm motion, against Pinocchio's full model
(rover rolling on the pipe, wheels spinning, momentum about the pipe axis conserved)."""
import numpy as np
import pinocchio as pin
import pytest

from piperack.core import geometry
from piperack.core import model as rm
from piperack.core import rover_dynamics as rd
from piperack.core.arm_reference import rover_pose
from piperack.core.internal_motion import internal_angle_jacobian, max_internal_angle_rate
from piperack.core.params import RackParams, RoverParams
from piperack.core.stabilization_task import arm_moment

ROVER, RACK = RoverParams(), RackParams()


@pytest.fixture(scope='module')
def robot():
    return rm.load_robot_model()


def _case(robot, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.9, 0.9, robot.n)
    dq = rng.uniform(-1.0, 1.0, robot.n)
    roll = float(rng.uniform(-0.3, 0.3))
    return q, dq, roll


def _full_model_theta_rate(robot, q, dq, roll):
    """theta' of the whole CoM when the arm moves at dq and the robot's momentum about the pipe axis
    stays zero, from the full model: phi' from G' M (G phi' + S dq) = 0."""
    full = robot.full
    data = full.createData()
    qf, G = rd.rolling_configuration(robot, ROVER, RACK.support, q, roll)
    S = np.zeros((full.nv, robot.n))
    for i, name in enumerate(robot.joint_names):
        S[full.joints[full.getJointId(name)].idx_v, i] = 1.0
    M = pin.crba(full, data, qf)
    M = np.triu(M) + np.triu(M, 1).T
    I_pipe = float(G @ M @ G)
    phi_dot = -float(G @ M @ S @ dq) / I_pipe
    v = G * phi_dot + S @ dq
    c = pin.centerOfMass(full, data, qf, v)
    vc = data.vcom[0]
    d = c[1:] - np.asarray(RACK.support.center)
    theta_dot = (-d[1] * vc[1] + d[0] * vc[2]) / (d @ d)
    return theta_dot, float(G @ M @ S @ dq), I_pipe, geometry.com_angle(c[1:], RACK.support.center)


@pytest.mark.parametrize('seed', range(8))
def test_internal_rate_equals_the_full_model_with_momentum_conserved(robot, seed):
    q, dq, roll = _case(robot, seed)
    data = rm.create_data(robot)
    rm._set_gravity(robot, data, roll)
    o = rover_pose(ROVER, RACK, roll).inverse().act(np.array([0.0, *RACK.support.center]))
    am = arm_moment(robot.arm, data.arm, q, dq, o)
    theta_dot, coupling, I_pipe, theta = _full_model_theta_rate(robot, q, dq, roll)
    # A_o q' is the kinetic coupling of the arm's motion with rolling, as the full model has it
    assert float(am.A_o @ dq) == pytest.approx(coupling, rel=1e-9, abs=1e-12)
    im = internal_angle_jacobian(robot, data, q, o, am.A_o, I_pipe)
    # The arm model lumps the rover into its base inertia 2e-5 m off the full model's CoM: that, not the
    # dynamics, sets the tolerance (theta 1e-4 rad at L = 0.2 m, rates 1e-3 relative).
    assert roll + im.theta_s == pytest.approx(theta, abs=1e-4)
    assert float(im.e @ dq) == pytest.approx(theta_dot, rel=1e-3)
    # without the roll term the rate is wrong by far more than that
    assert abs(float(im.dtheta_dq @ dq) - theta_dot) > 0.05 * abs(theta_dot)


def test_internal_angle_jacobian_is_the_derivative_of_the_com_angle(robot):
    q, dq, roll = _case(robot, 42)
    data = rm.create_data(robot)
    o = np.array([0.0, 0.01, -0.26])
    im = internal_angle_jacobian(robot, data, q, o, np.zeros(robot.n), 1.0)
    eps = 1e-6
    fd = (internal_angle_jacobian(robot, data, q + eps * dq, o, np.zeros(robot.n), 1.0).theta_s
          - internal_angle_jacobian(robot, data, q - eps * dq, o, np.zeros(robot.n), 1.0).theta_s) / (2 * eps)
    assert float(im.dtheta_dq @ dq) == pytest.approx(fd, rel=1e-6)
    assert np.allclose(im.e, im.dtheta_dq)


def test_max_rate_is_the_l1_bound_when_free_and_smaller_with_the_task(robot):
    rng = np.random.default_rng(3)
    e = rng.normal(size=robot.n)
    v = np.full(robot.n, 1.5)
    assert max_internal_angle_rate(e, None, v) == pytest.approx(1.5 * np.abs(e).sum(), rel=1e-9)
    J = rng.normal(size=(6, robot.n))
    held = max_internal_angle_rate(e, J, v)
    assert 0.0 < held < 1.5 * np.abs(e).sum()
    # a task that contains e itself leaves nothing
    assert max_internal_angle_rate(e, np.vstack([J, e]), v) == pytest.approx(0.0, abs=1e-9)
