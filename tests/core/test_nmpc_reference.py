"""The linear MPC against its nonlinear (CasADi + IPOPT) reference on paper Case 1."""
from __future__ import annotations

import numpy as np
import pytest

from piperack import resources
from piperack.cli.model_cmd import CASE1_THETA0, REST_CONFIGURATION
from piperack.core import model as rm
from piperack.core import mpc
from piperack.core import rover_dynamics as rd
from piperack.core.params import load_description

pytest.importorskip('casadi')
from piperack.core.mpc_params import MpcParams
from piperack.core.nmpc_reference import NmpcReference  # noqa: E402
from piperack.sim import rover_loop

STEPS = 150  # 1.5 s: theta is below 1e-3 rad by then, the remaining cost is < 1e-6


@pytest.fixture(scope='module')
def case1():
    desc = load_description(resources.config_path('robot.yaml'))
    robot = rm.load_robot_model()
    q = np.array(REST_CONFIGURATION)
    com = rm.robot_com(robot, rm.create_data(robot), q)
    rover, pipe = desc.robot.rover, desc.rack.support
    return rd.rover_model_from_urdf(robot, rover, pipe, q), (lambda th: rd.standing_geometry(rover, pipe, com, th))


@pytest.mark.parametrize('form', ['urdf', 'point_mass'])
def test_linear_mpc_matches_nonlinear_reference(case1, form):
    true, geo_at = case1
    params = MpcParams(use_arm_force=False, model_form=form)
    plant = true.with_form(form)
    x0 = np.array([CASE1_THETA0, 0.0])
    lin = rover_loop.closed_loop(mpc.MpcController(params, true).step, plant, geo_at, x0, STEPS, 0.01, params.mu)
    ref = NmpcReference(params, true)
    nl = rover_loop.closed_loop(ref.step, plant, geo_at, x0, STEPS, 0.01, params.mu)
    assert all(s == 'ok' for s in nl.statuses)
    c_lin, c_nl = rover_loop.closed_loop_cost(lin, params), rover_loop.closed_loop_cost(nl, params)
    assert abs(c_lin - c_nl) <= 0.05 * c_nl
    assert np.max(np.abs(lin.x[:, 0] - nl.x[:, 0])) < 0.02
    assert np.all(np.abs(nl.x[-1]) < 1e-2)
    assert np.all(nl.F_n[:, 1:] < 1e-6) and np.all(nl.F_n[:, 0] > 0.0)


def test_reference_imposes_the_nonlinear_theta_bound(case1):
    true, geo_at = case1
    ref = NmpcReference(MpcParams(use_arm_force=False), true)
    far = np.array([0.4, 0.0])  # beyond 20 deg: only a softened answer exists
    cmd = ref.step(far, geo_at(far[0]))
    assert cmd.ok and 'theta_bound' in cmd.softened
