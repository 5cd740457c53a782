"""Rover-pipe geometry of Sec. 6 (Fig. 5)."""
import math

import numpy as np
import pytest

from piperack import resources
from piperack.core import geometry as geo
from piperack.core import model as rm
from piperack.core.model import REST_CONFIGURATION
from piperack.core.params import load_description


@pytest.fixture(scope='module')
def setup():
    desc = load_description(resources.config_path('robot.yaml'))
    m = rm.load_robot_model()
    return desc.robot.rover, desc.rack.support, m, rm.create_data(m)


def test_standing_height_matches_reference(setup):
    rover, pipe, *_ = setup
    assert geo.standing_height(rover, pipe) == pytest.approx(0.2611, abs=1e-4)
    o = geo.standing_pose(rover, pipe, 0.3)
    for w in geo.wheel_centers(rover, o, 0.3):
        assert np.linalg.norm(w - np.array(pipe.center)) == pytest.approx(pipe.radius + rover.wheel_radius)


def test_symmetric_pose_gives_equal_sides(setup):
    rover, pipe, *_ = setup
    g = geo.rover_pipe_geometry(rover, pipe, geo.standing_pose(rover, pipe, 0.0), 0.0, np.array([0, 0, 0.05]))
    assert g.theta == pytest.approx(0.0, abs=1e-15)
    assert g.L == pytest.approx(0.2611 + 0.05, abs=1e-4)
    assert g.L1_dx == pytest.approx(g.L1_sx) and g.theta_s_dx == pytest.approx(g.theta_s_sx)
    assert g.gamma_s_dx == pytest.approx(g.gamma_s_sx) == pytest.approx(g.gamma_s)
    # Contact point at the wheel's polar angle atan2(wheel_y, height of the wheel centre).
    polar = math.atan2(rover.wheel_y, geo.standing_height(rover, pipe) + rover.wheel_z)
    assert g.theta_s_dx == pytest.approx(polar, abs=1e-3)
    # gamma_s by hand: angle at C0 between the downward vertical and the contact point.
    p = np.array(pipe.center) + pipe.radius * np.array([math.sin(polar), math.cos(polar)])
    c0 = np.array(pipe.center) + np.array([0.0, g.L])
    d = p - c0
    assert g.gamma_s == pytest.approx(math.atan2(abs(d[0]), -d[1]), abs=1e-9)
    assert g.contact_dx[0] > pipe.center[0] > g.contact_sx[0]  # wheel 1 is the +y side


def test_theta_sign_and_roll_for_theta_roundtrip(setup):
    rover, pipe, m, data = setup
    com = rm.robot_com(m, data, np.array(REST_CONFIGURATION))
    for theta in (-0.1745, 0.0, 0.25):
        roll = geo.roll_for_theta(rover, pipe, com, theta)
        g = geo.rover_pipe_geometry(rover, pipe, geo.standing_pose(rover, pipe, roll), roll, com)
        assert g.theta == pytest.approx(theta, abs=1e-12)
    # Positive theta about +x moves the CoM towards -y.
    g = geo.rover_pipe_geometry(rover, pipe, geo.standing_pose(rover, pipe, 0.2), 0.2, np.zeros(3))
    assert g.theta == pytest.approx(0.2) and g.contact_dx[1] > g.contact_sx[1]


def test_start_pose_against_reference(setup):
    """Case-1 start pose (rest configuration, theta = -0.1745; docs/ROBOT.md): the authors' code gives
    L ~ 0.204-0.209 with the CoM recomputed online (0.2017 with a 0.7 kg arm at theta = 0) and slip bounds of eq. (8) of
    about 2.1 and 1.9 N m, above the +-1 N m box.  Our reading of theta_s (docs/CONVENTIONS.md) gives
    1.67 and 1.87 N m: same ordering of magnitude and still above the box, within 20 %."""
    rover, pipe, m, data = setup
    com = rm.robot_com(m, data, np.array(REST_CONFIGURATION))
    roll = geo.roll_for_theta(rover, pipe, com, -0.1745)
    g = geo.rover_pipe_geometry(rover, pipe, geo.standing_pose(rover, pipe, roll), roll, com)
    assert 0.2015 <= g.L <= 0.209
    mu, mass, Rw = 0.85, 10.6, rover.wheel_radius
    den = g.L1_sx * math.cos(g.theta_s_dx) + g.L1_dx * math.cos(g.theta_s_sx)
    bounds = sorted(mu * mass * 9.81 * Rw * L * math.cos(g.theta) / den for L in (g.L1_sx, g.L1_dx))
    assert bounds[0] > 1.0
    assert bounds[0] == pytest.approx(1.9, rel=0.2) and bounds[1] == pytest.approx(2.1, rel=0.2)


def test_com_angle_rate_is_the_derivative_of_com_angle():
    d, d_dot = np.array([-0.2, 0.35]), np.array([0.7, -0.4])
    dt = 1e-7
    numeric = (geo.com_angle(d + d_dot * dt, np.zeros(2)) - geo.com_angle(d, np.zeros(2))) / dt
    assert geo.com_angle_rate(d, d_dot) == pytest.approx(numeric, rel=1e-5)
    assert geo.com_angle_rate(d, d) == 0.0   # moving along C_0 - O: no rotation about O


@pytest.mark.parametrize('roll', [-2.5, -0.1745, 0.0, 0.3, 3.0])
def test_roll_from_quaternion_inverts_a_rotation_about_x(roll):
    x, w = math.sin(0.5 * roll), math.cos(0.5 * roll)
    assert geo.roll_from_quaternion(x, 0.0, 0.0, w) == pytest.approx(roll, abs=1e-12)


def test_cross_is_bit_identical_to_numpy_for_vectors_and_rows():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    assert np.array_equal(geo.cross(a, b), np.cross(a, b))
    for x, y in zip(a[:50], b[:50]):
        assert np.array_equal(geo.cross(x, y), np.cross(x, y))
    assert np.array_equal(geo.cross(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])), [0, 0, 1.0])
