"""The closed loop on the rover model (piperack.sim.rover_loop): the plant's step, its truth and the cost."""
from __future__ import annotations

import numpy as np
import pytest

from piperack import resources
from piperack.core import model as rm
from piperack.core import rover_dynamics as rd
from piperack.core.mpc import MpcCommand
from piperack.core.mpc_params import MpcParams
from piperack.core.params import load_description
from piperack.sim import rover_loop

TS, MU = 0.01, 0.85


@pytest.fixture(scope='module')
def case1(robot_model):
    desc = load_description(resources.config_path('robot.yaml'))
    rover, pipe = desc.robot.rover, desc.rack.support
    q = np.array(rm.REST_CONFIGURATION)
    com = rm.robot_com(robot_model, rm.create_data(robot_model), q)
    geo_at = lambda th: rd.standing_geometry(rover, pipe, com, th)  # noqa: E731
    return rd.rover_model_from_urdf(robot_model, rover, pipe, q), geo_at


def _command(u: tuple[float, float, float]) -> MpcCommand:
    return MpcCommand(u=u, status='ok', active=(), softened=(), slack_max=0.0, solve_time_s=0.0, iterations=0,
                      F_n=(0.0,) * 4, tau_bound=(0.0, 0.0))


def test_the_loop_steps_the_model_with_the_command_and_the_moment_of_each_period(case1):
    plant, geo_at = case1
    u = (0.5, 0.2, -0.1)
    seen = []

    def step(x, geo):
        seen.append((x.copy(), geo.theta))
        return _command(u)

    moment = lambda t: 2.0 * t  # noqa: E731
    run = rover_loop.closed_loop(step, plant, geo_at, np.array([-0.1, 0.05]), 5, TS, MU, moment=moment)
    assert run.t.tolist() == pytest.approx([k * TS for k in range(6)])
    assert run.statuses == ('ok',) * 5 and run.step_time_s.shape == (5,)
    x = np.array([-0.1, 0.05])
    for k in range(5):
        geo = geo_at(float(x[0]))
        np.testing.assert_array_equal(seen[k][0], x)   # the controller sees the plant's state
        assert seen[k][1] == pytest.approx(x[0], abs=1e-9)   # in the geometry of that state
        truth = rd.support_constraints(plant, geo, x, np.array(u), MU)
        np.testing.assert_array_equal(run.F_n[k], (truth.F_n1, truth.F_n2, truth.F_n3, truth.F_n4))
        np.testing.assert_array_equal(run.tau_bound[k], (truth.tau_bound_1, truth.tau_bound_2))
        x = rd.plant_step(plant, geo, x, np.array(u), TS, 10, moment(k * TS))
        np.testing.assert_array_equal(run.x[k + 1], x)
    np.testing.assert_array_equal(run.u, np.tile(u, (5, 1)))


def test_closed_loop_cost_is_the_stage_cost_of_the_realised_run(case1):
    plant, geo_at = case1
    run = rover_loop.closed_loop(lambda x, g: _command((0.0, 0.3, 0.3)), plant, geo_at, np.array([0.02, 0.0]), 3,
                                 TS, MU)
    params = MpcParams(q_diag=(2.0, 3.0), r_diag=(1.0, 5.0, 7.0))
    expected = sum(2.0 * x[0] ** 2 + 3.0 * x[1] ** 2 for x in run.x[:3]) + 3 * (5.0 + 7.0) * 0.3 ** 2
    assert rover_loop.closed_loop_cost(run, params) == pytest.approx(expected, rel=1e-12)
