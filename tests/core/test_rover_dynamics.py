"""Model (6), its Jacobians, the physical inertia about the pipe axis, and constraints (7), (8)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from piperack import resources
from piperack.cli.model_cmd import CASE1_THETA0, REST_CONFIGURATION
from piperack.core import model as rm
from piperack.core import rover_dynamics as rd
from piperack.core.params import load_description

TS = 0.01


@pytest.fixture(scope='module')
def setup():
    desc = load_description(resources.config_path('robot.yaml'))
    robot = rm.load_robot_model()
    return desc, robot


def _case(setup, q):
    desc, robot = setup
    rover, pipe = desc.robot.rover, desc.rack.support
    com = rm.robot_com(robot, rm.create_data(robot), q)
    model = rd.rover_model_from_urdf(robot, rover, pipe, q)
    return model, (lambda th: rd.standing_geometry(rover, pipe, com, th))


@pytest.mark.parametrize('form', ['urdf', 'point_mass'])
def test_jacobians_match_finite_differences(setup, form):
    model, geo_at = _case(setup, np.array(REST_CONFIGURATION))
    model = model.with_form(form)
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-1, 1)])
        u = rng.uniform(-1, 1, 3)
        geo = geo_at(x[0])
        A, B = rd.jacobians(model, geo, x, TS)
        h = 1e-6
        for j in range(2):
            e = np.zeros(2)
            e[j] = h
            fd = (rd.discrete_step(model, geo, x + e, u, TS) - rd.discrete_step(model, geo, x - e, u, TS)) / (2 * h)
            np.testing.assert_allclose(A[:, j], fd, atol=1e-8)
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            fd = (rd.discrete_step(model, geo, x, u + e, TS) - rd.discrete_step(model, geo, x, u - e, TS)) / (2 * h)
            np.testing.assert_allclose(B[:, j], fd, atol=1e-8)


def test_point_mass_form_is_eq_6(setup):
    model, geo_at = _case(setup, np.array(REST_CONFIGURATION))
    model = model.with_form('point_mass')
    geo = geo_at(-0.1)
    x, u = np.array([-0.1, 0.3]), np.array([2.0, 0.4, -0.7])
    m, L, rw, g = model.mass, geo.L, model.wheel_radius, model.g
    expected = x[1] + TS * (g * math.sin(x[0]) / L + u[0] / (m * L) + math.cos(geo.theta_s_dx) / (m * L * rw) * u[1]
                            + math.cos(geo.theta_s_sx) / (m * L * rw) * u[2])
    np.testing.assert_allclose(rd.discrete_step(model, geo, x, u, TS), [x[0] + TS * x[1], expected], rtol=1e-12)


def test_urdf_inertia_and_fall_rate_match_the_physics_plant(setup):
    # Measured plant facts (docs/ROBOT.md): I_pipe = 0.765 kg m^2, free fall theta_ddot(0) = -5.09 rad/s^2
    # simulated (arm straight), against -8.44 from the point-mass model (6).
    model, geo_at = _case(setup, np.zeros(21))
    geo = geo_at(CASE1_THETA0)
    assert model.inertia(geo.L) == pytest.approx(0.765, rel=0.01)
    assert rd.acceleration(model, geo, CASE1_THETA0, np.zeros(3)) == pytest.approx(-5.09, rel=0.01)
    point = model.with_form('point_mass')
    assert point.inertia(geo.L) == pytest.approx(model.mass * geo.L ** 2)
    assert rd.acceleration(point, geo, CASE1_THETA0, np.zeros(3)) < -8.0


def test_pipe_inertia_decomposes_into_centroidal_parallel_axis_and_wheel_spin(setup):
    # I_pipe = I_G,xx (rigid robot about its CoM) + m L^2 (parallel axis)
    #          + 4 I_w [((R_p + R_w)/R_w)^2 - 1] (the wheels spin faster than the rigid roll, by rolling)
    import pinocchio as pin
    desc, robot = setup
    rover, pipe = desc.robot.rover, desc.rack.support
    q_arm = np.array(REST_CONFIGURATION)
    full = robot.full
    data = full.createData()
    q = pin.neutral(full)
    for i, name in enumerate(robot.joint_names):
        q[full.joints[full.getJointId(name)].idx_q] = q_arm[i]
    pin.ccrba(full, data, q, np.zeros(full.nv))
    ig_xx = data.Ig.inertia[0, 0]
    com = rm.robot_com(robot, rm.create_data(robot), q_arm)
    L = rd.standing_geometry(rover, pipe, com, 0.0).L
    ratio = (pipe.radius + rover.wheel_radius) / rover.wheel_radius
    expected = ig_xx + robot.total_mass * L ** 2 + 4 * rover.wheel_inertia * (ratio ** 2 - 1.0)
    assert rd.pipe_axis_inertia(robot, rover, pipe, q_arm) == pytest.approx(expected, rel=1e-6)


def test_wheel_torque_maps_to_pipe_ratio_in_urdf_form(setup):
    model, geo_at = _case(setup, np.array(REST_CONFIGURATION))
    geo = geo_at(0.0)
    _, beta = rd.dynamics_coefficients(model, geo)
    inertia = model.inertia(geo.L)
    assert beta[1] * inertia == pytest.approx(model.pipe_radius / model.wheel_radius)
    assert beta[2] == beta[1]
    assert beta[0] * inertia == pytest.approx(geo.L)  # F_p's moment about the pipe axis is L u1


def test_wheel_force_coefficients_follow_the_contact_points(setup):
    # F_w1 acts at wheel 1's (dx, +y) contact, tangent to the pipe in the +theta sense, |F| = tau/R_w.
    desc, _ = setup
    model, geo_at = _case(setup, np.array(REST_CONFIGURATION))
    center = np.asarray(desc.rack.support.center)
    theta = -0.12
    geo = geo_at(theta)
    c = rd.constraint_coefficients(model, geo, 0.85)
    n0 = np.array([math.sin(theta), -math.cos(theta)])
    t0 = np.array([-math.cos(theta), -math.sin(theta)])
    for contact, j in ((geo.contact_dx, 1), (geo.contact_sx, 2)):
        r = (contact - center) / np.linalg.norm(contact - center)
        tangent = np.array([-r[1], r[0]])  # d/dalpha of (-sin alpha, cos alpha)
        force = tangent / model.wheel_radius
        assert force @ n0 == pytest.approx(c.n_u[j], abs=1e-9)
        assert force @ t0 == pytest.approx(c.t_u[j], abs=1e-9)
        # moment about the pipe axis of the contact force = (R_p / R_w) tau
        arm = contact - center
        assert arm[0] * force[1] - arm[1] * force[0] == pytest.approx(model.pipe_radius / model.wheel_radius)


def test_support_constraints_values_and_lever_rule(setup):
    model, geo_at = _case(setup, np.array(REST_CONFIGURATION))
    theta = CASE1_THETA0
    geo = geo_at(theta)
    s = rd.support_constraints(model, geo, np.array([theta, 0.0]), np.zeros(3), 0.85)
    mg = model.mass * model.g
    assert s.F_n1 == pytest.approx(mg * math.cos(theta))
    assert s.F_n2 == pytest.approx(abs(mg * math.sin(theta)) - math.tan(geo.gamma_s) * mg * math.cos(theta))
    # (8): each wheel's bound is proportional to the CoM's distance from the OTHER wheel (lever rule).
    assert s.tau_bound_1 / s.tau_bound_2 == pytest.approx(geo.L1_sx / geo.L1_dx)
    den = geo.L1_sx * math.cos(geo.theta_s_dx) + geo.L1_dx * math.cos(geo.theta_s_sx)
    assert s.tau_bound_1 == pytest.approx(0.85 * mg * model.wheel_radius * geo.L1_sx * math.cos(theta) / den)
    assert s.F_n3 == pytest.approx(-s.tau_bound_1)
    t = rd.support_constraints(model, geo, np.array([theta, 0.0]), np.array([0.0, 3.0, -0.5]), 0.85)
    assert t.F_n3 == pytest.approx(3.0 - t.tau_bound_1) and t.F_n3 > 0.0
    assert 1.5 < s.tau_bound_1 < 2.2 and 1.5 < s.tau_bound_2 < 2.2  # so the +-1 N m box is the active limit


def test_plant_step_converges_to_the_continuous_solution(setup):
    model, geo_at = _case(setup, np.array(REST_CONFIGURATION))
    geo = geo_at(0.0)
    x, u = np.array([-0.1, 0.0]), np.array([0.0, 0.3, 0.3])
    coarse = rd.plant_step(model, geo, x, u, 0.05, substeps=5)
    fine = rd.plant_step(model, geo, x, u, 0.05, substeps=200)
    np.testing.assert_allclose(coarse, fine, atol=1e-7)
    # and explicit Euler (6) is first-order close to it over one Ts
    np.testing.assert_allclose(rd.discrete_step(model, geo, x, u, TS), rd.plant_step(model, geo, x, u, TS), atol=1e-3)
