"""The Sec. 6 state from a measurement (piperack.core.com_state): against Pinocchio's whole-robot CoM
and a finite difference of theta."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from piperack import resources
from piperack.core import geometry
from piperack.core import model as rm
from piperack.core.com_state import com_state
from piperack.core.params import load_description

THETA0 = -0.1745
ROLL_RATE = 0.3


@pytest.fixture(scope='module')
def setup():
    desc = load_description(resources.config_path('robot.yaml'))
    model = rm.load_robot_model()
    return desc.robot.rover, desc.rack.support, model, rm.create_data(model)


def _standing(rover, pipe, model, data, q, theta, roll_rate):
    """Origin, roll and origin rate of the rover standing on the pipe with its CoM at ``theta``."""
    roll = geometry.roll_for_theta(rover, pipe, rm.robot_com(model, data, q), theta)
    h = geometry.standing_height(rover, pipe)
    # Standing on the pipe: the origin turns about the pipe centre with the roll.
    rate = roll_rate * h * np.array([-math.cos(roll), -math.sin(roll)])
    return geometry.standing_pose(rover, pipe, roll), roll, rate


def _full_model(model):
    """The whole-robot URDF model with the planar joints' placeholder links (1e-4 kg each) moved to S's
    origin, where the arm model lumps them; the URDF keeps rover_y's at z = 0 of W (a 2e-5 rad shift
    of theta at the Case-1 pose)."""
    full = pin.Model(model.full)
    s_id = full.getJointId(rm.ROVER_JOINTS[-1])
    for name in rm.ROVER_JOINTS[:-1]:
        j = full.getJointId(name)
        full.inertias[s_id] = full.inertias[s_id] + pin.Inertia(full.inertias[j].mass, np.zeros(3), np.zeros((3, 3)))
        full.inertias[j] = pin.Inertia.Zero()
    return full


def _full_configuration(full, model, origin, roll, origin_rate, roll_rate, q, dq):
    """(q, v) of the whole-robot URDF model: planar rover joints, wheels at rest, the arm."""
    q_full, v_full = pin.neutral(full), np.zeros(full.nv)
    rover = dict(zip(rm.ROVER_JOINTS, zip((origin[0], origin[1], roll), (origin_rate[0], origin_rate[1], roll_rate))))
    arm = dict(zip(model.joint_names, zip(q, dq)))
    for name, (pos, vel) in {**rover, **arm}.items():
        joint = full.joints[full.getJointId(name)]
        q_full[joint.idx_q], v_full[joint.idx_v] = pos, vel
    return q_full, v_full


def test_theta_and_rate_match_pinocchio_whole_robot_com(setup):
    rover, pipe, model, data = setup
    q = np.array(rm.REST_CONFIGURATION)
    dq = np.linspace(-0.2, 0.3, model.n)
    origin, roll, rate = _standing(rover, pipe, model, data, q, THETA0, ROLL_RATE)
    st = com_state(model, data, rover, pipe, origin, roll, rate, ROLL_RATE, q, dq)

    full = _full_model(model)
    full_data = full.createData()
    com = pin.centerOfMass(full, full_data, *_full_configuration(full, model, origin, roll, rate, ROLL_RATE, q, dq))
    d = com[1:3] - np.asarray(pipe.center)
    d_dot = full_data.vcom[0][1:3]
    assert st.theta == pytest.approx(math.atan2(-d[0], d[1]), abs=1e-12)
    assert st.theta == pytest.approx(THETA0, abs=1e-9)
    assert st.theta_dot == pytest.approx((d[0] * d_dot[1] - d[1] * d_dot[0]) / (d @ d), rel=1e-9)
    assert st.x.tolist() == [st.theta, st.theta_dot]


def test_theta_dot_is_the_rate_of_theta(setup):
    rover, pipe, model, data = setup
    q = np.array(rm.REST_CONFIGURATION)
    dq = np.linspace(-0.2, 0.3, model.n)
    origin, roll, rate = _standing(rover, pipe, model, data, q, THETA0, ROLL_RATE)
    st = com_state(model, data, rover, pipe, origin, roll, rate, ROLL_RATE, q, dq)
    assert abs(st.theta_dot) > 0.1   # the arm's and the roll's rates both enter: a rate to compare

    dt = 1e-6
    roll2 = roll + ROLL_RATE * dt
    o2 = geometry.standing_pose(rover, pipe, roll2)
    st2 = com_state(model, data, rover, pipe, o2, roll2, np.zeros(2), 0.0, q + dq * dt, dq)
    assert st.theta_dot == pytest.approx((st2.theta - st.theta) / dt, rel=1e-4)
