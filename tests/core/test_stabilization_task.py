"""Priority 2 (Sec. 7.2): the paper's term vanishes, ours moves the arm and reproduces RNEA's reaction."""

import numpy as np
import pinocchio as pin
import pytest

from piperack.core import model as rm
from piperack.core.arm_params import StabilizationParams
from piperack.core.arm_reference import rover_pose
from piperack.core.hybrid_control import HybridController, selection_matrix
from piperack.core.params import RackParams, RoverParams
from piperack.core.redundancy import damped_task_inverse, null_space_projector
from piperack.core.stabilization_task import (
    StabilizationRequest,
    arm_moment,
    contact_force_change,
    paper_stabilizing_term,
    pressing_lever,
    stabilization_acceleration,
)

ROLL = -0.1


@pytest.fixture(scope='module')
def setup():
    m = rm.load_robot_model()
    d = rm.create_data(m)
    rng = np.random.default_rng(11)
    q = rng.uniform(-0.7, 0.7, m.n)
    dq = rng.uniform(-0.5, 0.5, m.n)
    rm._set_gravity(m, d, ROLL)
    ctl = HybridController(m, RoverParams(), RackParams())
    o = ctl.pipes_in_rover_frame(ROLL)[0]
    J = rm.body_jacobian(m, d, q)
    B = rm.mass_matrix(m, d, q)
    Bi = np.linalg.inv(B)
    task = damped_task_inverse(J, Bi, 0.0, 0.0)
    N1 = null_space_projector(J, task.pinv)
    return m, d, q, dq, o, J, Bi, N1


def test_pipe_axis_is_where_the_standing_pose_puts_it(setup):
    m, d, q, dq, o, *_ = setup
    T = rover_pose(RoverParams(), RackParams(), ROLL)
    assert np.allclose(T.act(o)[1:], RackParams().support.center, atol=1e-12)


def test_paper_term_vanishes_and_ours_does_not(setup):
    m, d, q, dq, o, J, Bi, N1 = setup
    F_p = np.array([0.0, -3.0, -8.0, 0.0, 0.0, 0.0])
    u_paper = paper_stabilizing_term(J, Bi, selection_matrix(0.3), F_p)
    assert np.linalg.norm(u_paper) > 1.0
    assert np.linalg.norm(N1 @ u_paper) < 1e-12 * np.linalg.norm(u_paper) * np.linalg.cond(J @ Bi @ J.T)
    am = arm_moment(m.arm, d.arm, q, dq, o)
    ours = stabilization_acceleration(am, StabilizationRequest(moment=1.5), StabilizationParams(),
                                      np.zeros(m.n), N1, Bi)
    assert np.linalg.norm(ours.ddq) > 1e-2
    assert np.abs(J @ ours.ddq).max() < 1e-9 * max(1.0, np.abs(ours.ddq).max())
    # it delivers the requested rate of the static moment, sigma'' = -k_d (sigma' - k_r M*)
    p = StabilizationParams()
    want = -p.k_d * (am.sigma_dot - p.k_r * 1.5)
    assert am.J_sigma @ ours.ddq + am.sigma_bias == pytest.approx(want, rel=1e-6)


def test_arm_moment_equals_the_rnea_base_reaction(setup):
    """y = sigma + rho is the moment about the pipe axis of the wrench the arm exerts on S (RNEA)."""
    m, d, q, dq, o, *_ = setup
    ddq = np.random.default_rng(2).uniform(-2, 2, m.n)
    am = arm_moment(m.arm, d.arm, q, dq, o)
    pin.rnea(m.arm, d.arm, q, dq, ddq)
    f = d.arm.oMi[1].act(d.arm.f[1])
    y_rnea = -(f.angular - np.cross(o, f.linear))[0]
    assert am.sigma + am.reaction(ddq) == pytest.approx(y_rnea, abs=1e-10)
    # static part: the weight of the arm about the pipe axis
    c = rm.arm_com(m, d, q)
    G = m.arm_mass * rm.gravity_in_rover_frame(ROLL)
    assert am.sigma == pytest.approx(np.cross(c - o, G)[0], abs=1e-12)


def test_sigma_derivatives_match_finite_differences(setup):
    m, d, q, dq, o, *_ = setup
    h = 1e-5
    s = [arm_moment(m.arm, d.arm, q + k * h * dq, dq, o).sigma for k in (-1, 0, 1)]
    am = arm_moment(m.arm, d.arm, q, dq, o)
    assert am.sigma_dot == pytest.approx((s[2] - s[0]) / (2 * h), rel=1e-6)
    assert am.sigma_bias == pytest.approx((s[2] - 2 * s[1] + s[0]) / h ** 2, rel=1e-3, abs=1e-4)


def test_reaction_is_limited_by_the_wheels_headroom(setup):
    m, d, q, dq, o, J, Bi, N1 = setup
    am = arm_moment(m.arm, d.arm, q, dq, o)
    p = StabilizationParams()
    free = stabilization_acceleration(am, StabilizationRequest(moment=2.0), p, np.zeros(m.n), N1, Bi)
    assert free.scale == 1.0
    tight = StabilizationRequest(moment=2.0, wheel_torques=(0.999, -0.9995))
    assert tight.wheel_headroom == pytest.approx((0.1368 / 0.035) * 0.0015)
    limited = stabilization_acceleration(am, tight, p, np.zeros(m.n), N1, Bi)
    assert abs(limited.reaction) <= tight.wheel_headroom + 1e-12
    assert abs(limited.reaction) < abs(free.reaction)
    saturated = stabilization_acceleration(am, StabilizationRequest(2.0, (1.0, -1.0)), p, np.zeros(m.n), N1, Bi)
    assert saturated.scale == 0.0 and not np.any(saturated.ddq)


def test_pressing_lever_is_the_moment_of_the_pipes_push_back():
    o = np.array([0.0, 0.0, -0.26])
    tip = np.array([0.1, -0.48, -0.12])
    z_b = np.array([0.0, 0.6, 0.8])
    lever = pressing_lever(tip, z_b, o)
    # the pipe pushes the probe with -f z_B at the tip: its moment about the x axis through o, per newton
    assert lever == pytest.approx(np.cross(tip - o, -z_b)[0], abs=1e-15)
    assert pressing_lever(o + 0.3 * z_b, z_b, o) == pytest.approx(0.0, abs=1e-15)   # along the radius: none


@pytest.mark.parametrize('moment, f_des, want', [
    (-0.48, 9.0, -1.0),       # the requested moment through the lever
    (0.96, 9.0, 2.0),
    (-4.8, 9.0, -4.0),        # |Delta f| <= contact_max_change
    (-4.8, 3.0, -2.0),        # f_des + Delta f >= contact_min_force
    (9.6, 3.0, 4.0),
    (-0.48, 0.5, 0.0),        # below the floor already: never pull
])
def test_contact_force_change_realises_the_moment_within_its_bounds(moment, f_des, want):
    p = StabilizationParams(contact_assist=True, contact_min_force=1.0, contact_max_change=4.0)
    assert contact_force_change(moment, 0.48, f_des, p) == pytest.approx(want)


def test_contact_force_change_is_off_without_a_lever():
    p = StabilizationParams(contact_assist=True, min_lever=0.05)
    assert contact_force_change(1.0, 0.01, 6.0, p) == 0.0
    assert contact_force_change(1.0, -0.48, 6.0, p) == pytest.approx(-1.0 / 0.48)
