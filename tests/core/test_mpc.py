"""Linear MPC of Section 6 in closed loop on the rover model, without ROS (paper Case 1 and F_p assist)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from piperack import resources
from piperack.cli.model_cmd import CASE1_THETA0, REST_CONFIGURATION
from piperack.core import model as rm
from piperack.core import mpc
from piperack.core import rover_dynamics as rd
from piperack.core.mpc_params import MpcParams
from piperack.core.params import load_description
from piperack.sim import rover_loop

X0 = np.array([CASE1_THETA0, 0.0])
TOL = 1e-6
# No chattering: over the whole run each wheel torque's total variation sum_k |u_{k+1} - u_k| stays within
# 1.5 N m: one monotone descent from the +1 N m limit to the hold torque plus a small overshoot.  A
# +-0.1 N m chatter at 100 Hz would add 20 N m per second.
TV_BOUND = 1.5


@pytest.fixture(scope='module')
def case1():
    desc = load_description(resources.config_path('robot.yaml'))
    robot = rm.load_robot_model()
    q = np.array(REST_CONFIGURATION)
    com = rm.robot_com(robot, rm.create_data(robot), q)
    rover, pipe = desc.robot.rover, desc.rack.support
    true = rd.rover_model_from_urdf(robot, rover, pipe, q)
    return true, (lambda th: rd.standing_geometry(rover, pipe, com, th))


def _run(case1, params, steps, plant_form=None):
    true, geo_at = case1
    ctrl = mpc.MpcController(params, true)
    plant = true.with_form(plant_form or params.model_form)
    return ctrl, rover_loop.closed_loop(ctrl.step, plant, geo_at, X0, steps, params.sample_time, params.mu)


def _settle_index(theta, tol=1e-3):
    out = np.nonzero(np.abs(theta) >= tol)[0]
    return out[-1] + 1


@pytest.mark.parametrize('form', ['urdf', 'point_mass'])
def test_case1_recovers_with_saturated_wheels_and_all_constraints(case1, form):
    params = MpcParams(use_arm_force=False, model_form=form)
    _, run = _run(case1, params, 300)
    theta = run.x[:, 0]
    assert _settle_index(theta) < 300  # |theta| < 1e-3 rad within 3 s, and stays there
    assert np.all(np.abs(theta[_settle_index(theta):]) < 1e-3)
    np.testing.assert_allclose(run.u[0], [0.0, 1.0, 1.0], atol=1e-9)  # wheels at their limit at the start
    assert all(s == 'ok' for s in run.statuses)
    # (7), (8) on the plant's truth at every step, (9) on inputs and states
    assert np.all(run.F_n[:, 0] > -TOL)
    assert np.all(run.F_n[:, 1:] < TOL)
    assert np.all(np.abs(run.u[:, 0]) <= TOL)
    assert np.all(np.abs(run.u[:, 1:]) <= 1.0 + TOL)
    assert np.all(np.abs(theta) <= math.radians(20.0) + TOL)
    tv = np.abs(np.diff(run.u, axis=0)).sum(axis=0)
    assert np.all(tv <= TV_BOUND), tv


def test_point_mass_model_settles_faster_than_the_physical_one(case1):
    # (6) understates the inertia (m L^2 ~ 0.46 against I_pipe ~ 0.79 kg m^2), so its closed loop is faster;
    # the point-mass MPC still stabilises the physical plant.
    point = MpcParams(use_arm_force=False, model_form='point_mass')
    _, fast = _run(case1, point, 300)
    _, physical = _run(case1, dataclasses.replace(point, model_form='urdf'), 300)
    _, cross = _run(case1, point, 300, plant_form='urdf')
    assert _settle_index(fast.x[:, 0]) < _settle_index(physical.x[:, 0])
    assert _settle_index(cross.x[:, 0]) < 300


def test_arm_force_saturates_and_recovers_when_wheels_alone_cannot(case1):
    # Wheels limited to 0.3 N m: their generalised torque 2 (R_p/R_w) 0.3 = 2.35 N m < m g L sin(theta0)
    # = 3.9 N m, so only F_p (moment L u1 <= 2.03 N m) can recover.
    weak = MpcParams(use_arm_force=True, wheel_torque_limit=0.3, terminal_slack_weight=1.0e4)
    _, run = _run(case1, weak, 300)
    assert np.max(np.abs(run.u[:, 0])) == pytest.approx(10.0, abs=TOL)
    assert np.all(np.abs(run.u[:, 0]) <= 10.0 + TOL)
    assert np.all(np.abs(run.x[-50:, 0]) < 1e-3)
    _, fall = _run(case1, dataclasses.replace(weak, use_arm_force=False), 300)
    fell = np.abs(fall.x[:, 0]) > math.radians(20.0)
    assert fell.any()
    k = int(np.argmax(fell))
    assert any(s == 'softened' for s in fall.statuses[:k])  # the theta bound could not hold: reported


def test_mass_error_of_fifty_percent_still_stabilises(case1):
    params = MpcParams(use_arm_force=False, mass_scale=1.5)
    _, run = _run(case1, params, 300)
    assert np.all(np.abs(run.x[-30:, 0]) < 1e-3)
    assert np.all(run.F_n[:, 1:] < TOL)


def test_non_finite_input_returns_last_safe_command(case1):
    true, geo_at = case1
    ctrl = mpc.MpcController(MpcParams(use_arm_force=False), true)
    good = ctrl.step(X0, geo_at(X0[0]))
    assert good.ok and good.u[1] == pytest.approx(1.0)
    bad = ctrl.step(np.array([math.nan, 0.0]), geo_at(X0[0]))
    assert bad.status.startswith('error') and not bad.ok
    assert bad.u == good.u
    broken = dataclasses.replace(geo_at(X0[0]), L=math.inf)
    assert ctrl.step(X0, broken).status == 'error: non-finite input'
    assert ctrl.step(np.array([0.0]), geo_at(0.0)).status.startswith('error')  # wrong shape: no exception


def test_solver_is_built_once_and_updated_in_place(case1, monkeypatch):
    # Counted through OSQP's own interface: one setup for the whole run, then one update per step.
    calls = {'setup': 0, 'update': 0}

    class CountingOSQP(mpc.osqp.OSQP):
        def setup(self, *args, **kwargs):
            calls['setup'] += 1
            return super().setup(*args, **kwargs)

        def update(self, *args, **kwargs):
            calls['update'] += 1
            return super().update(*args, **kwargs)

    monkeypatch.setattr(mpc.osqp, 'OSQP', CountingOSQP)
    true, geo_at = case1
    ctrl = mpc.MpcController(MpcParams(use_arm_force=False), true)
    first = ctrl.step(X0, geo_at(X0[0]))
    assert first.ok and calls['setup'] == 1
    x = X0.copy()
    iterations = []
    for _ in range(20):
        before = calls['update']
        cmd = ctrl.step(x, geo_at(x[0]))
        assert cmd.ok and calls['update'] > before
        iterations.append(cmd.iterations)
        x = rd.plant_step(true, geo_at(x[0]), x, np.array(cmd.u), 0.01)
    assert calls['setup'] == 1
    assert min(iterations) <= 25 < first.iterations  # warm start: far fewer iterations than the cold first solve


def test_status_names_active_and_softened_constraints(case1):
    true, geo_at = case1
    ctrl = mpc.MpcController(MpcParams(use_arm_force=False), true)
    cmd = ctrl.step(X0, geo_at(X0[0]))
    assert set(cmd.active) >= {'tau_w1_bound', 'tau_w2_bound'}
    assert cmd.softened == () and cmd.slack_max < 1e-5
    truth = rd.support_constraints(true, geo_at(X0[0]), X0, np.array(cmd.u), 0.85)
    assert cmd.F_n == pytest.approx((truth.F_n1, truth.F_n2, truth.F_n3, truth.F_n4))
    # far beyond the theta bound nothing can be feasible: softened, still a command
    far = np.array([math.radians(25.0), 1.0])
    soft = ctrl.step(far, geo_at(far[0]))
    assert soft.ok and 'theta_bound' in soft.softened and soft.slack_max > 0.0


def test_terminal_weight_solves_the_riccati_equation(case1):
    true, geo_at = case1
    params = MpcParams(use_arm_force=False)
    geo = geo_at(0.0)
    P = mpc.terminal_weight(true, geo, params)
    A, B = rd.jacobians(true, geo, np.zeros(2), params.sample_time)
    B = B[:, 1:]
    Q, R = np.diag(params.q_diag), np.diag(params.r_diag[1:])
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(A.T @ P @ A - A.T @ P @ B @ K + Q, P, rtol=1e-9)
    assert np.all(np.abs(np.linalg.eigvals(A - B @ K)) < 1.0)


@pytest.mark.parametrize('mass_scale', [1.0, 1.5])
def test_constant_external_moment_is_rejected_with_zero_steady_state_error(case1, mass_scale):
    # -3 N m about the pipe axis (the 9 N probe contact's order), unknown to the controller.  Without the
    # observer the regulator settles where its cheap-state cost balances the wheels: theta ~ -0.04..-0.07.
    true, geo_at = case1
    runs, ctrls = {}, {}
    for c in (0.0, 0.05):
        params = MpcParams(mass_scale=mass_scale, disturbance_filter=c)
        ctrls[c] = mpc.MpcController(params, true)
        runs[c] = rover_loop.closed_loop(ctrls[c].step, true, geo_at, np.zeros(2), 600, params.sample_time, params.mu,
                                         moment=-3.0)
        assert all(s == 'ok' for s in runs[c].statuses)
        assert np.all(runs[c].F_n[:, 1:] < TOL)      # (7), (8) held in the plant's truth throughout
    assert abs(runs[0.0].x[-1, 0]) > 0.03
    assert np.all(np.abs(runs[0.05].x[-100:, 0]) < 1e-5)
    assert ctrls[0.0].disturbance == 0.0                          # the observer off estimates nothing
    assert ctrls[0.05].disturbance == pytest.approx(-3.0, abs=1e-3)  # the observer's estimate of the moment
    # the wheels carry the moment: 2 (R_p / R_w) tau = 3 N m at theta = 0
    ratio = true.pipe_radius / true.wheel_radius
    assert ratio * (runs[0.05].u[-1, 1] + runs[0.05].u[-1, 2]) + geo_at(0.0).L * runs[0.05].u[-1, 0] \
        == pytest.approx(3.0, rel=1e-3)


def test_disturbance_observer_off_by_default_and_validated(case1):
    true, geo_at = case1
    ctrl = mpc.MpcController(MpcParams(), true)
    for _ in range(3):
        cmd = ctrl.step(np.array([0.01, 0.0]), geo_at(0.01))
    assert cmd.disturbance == 0.0
    with pytest.raises(ValueError, match='disturbance_filter'):
        MpcParams(disturbance_filter=1.5).validate()


def test_theta_filter_attenuates_measurement_noise_in_closed_loop(case1):
    # sigma = 0.01 rad on the measured theta (theta_dot clean), as in the Case-2 scenario: the filtered
    # MPC's wheel torques jitter far less (measured 0.11x) and the plant's theta a little less (0.75x: the
    # estimate's error is slow, and that part the plant follows), and it still rejects the moment.
    true, geo_at = case1
    spread = {}
    for c in (1.0, 0.05):
        params = MpcParams(disturbance_filter=0.05, theta_filter=c)
        ctrl = mpc.MpcController(params, true)
        rng = np.random.default_rng(5)
        def noisy(x, geo, ctrl=ctrl, rng=rng):
            return ctrl.step(x + np.array([0.01 * rng.standard_normal(), 0.0]), geo)
        run = rover_loop.closed_loop(noisy, true, geo_at, np.zeros(2), 800, params.sample_time, params.mu, moment=-3.0)
        spread[c] = (np.std(run.u[-400:, 1]), np.std(run.x[-400:, 0]), abs(np.mean(run.x[-400:, 0])))
    print('wheel torque / theta std, filtered over raw:', spread[0.05][0] / spread[1.0][0],
          spread[0.05][1] / spread[1.0][1])
    assert spread[0.05][0] < 0.3 * spread[1.0][0]
    assert spread[0.05][1] < 0.85 * spread[1.0][1]
    assert spread[0.05][2] < 2e-3
    with pytest.raises(ValueError, match='theta_filter'):
        MpcParams(theta_filter=0.0).validate()


def test_offset_free_target_respects_the_bounds_and_holds_the_disturbance():
    beta, r = (0.258, 5.35, 5.35), np.array([0.1, 0.01, 0.01])
    hi = np.array([10.0, 0.495, 0.495])
    small = mpc.offset_free_target(beta, 2.0, r, hi)
    assert np.dot(beta, small) == pytest.approx(-2.0)
    assert np.all(np.abs(small) < hi)
    # unbounded: the minimum of u'Ru on the equality
    w = np.asarray(beta) / r
    assert small == pytest.approx(-2.0 * w / np.dot(beta, w))
    big = mpc.offset_free_target(beta, 6.0, r, hi)
    assert big[1:] == pytest.approx([-0.495, -0.495])             # the wheels at their share ...
    assert np.dot(beta, big) == pytest.approx(-6.0)               # ... and F_p carries the rest
    no_arm = mpc.offset_free_target(beta, 6.0, r, np.array([0.0, 0.495, 0.495]))
    assert no_arm[0] == 0.0 and no_arm[1:] == pytest.approx([-0.495, -0.495])


def test_moment_beyond_the_wheels_is_held_with_f_p_and_not_without(case1):
    # A moment ramped to -3 N m over 2 s (as a probe's force ramp) against wheels of 0.3 N m
    # (2 R_p / R_w 0.3 = 2.35 N m): only F_p can make up the rest.
    true, geo_at = case1
    def ramp(t):
        return -3.0 * min(max((t - 0.5) / 2.0, 0.0), 1.0)
    runs = {}
    for use in (True, False):
        params = MpcParams(wheel_torque_limit=0.3, disturbance_filter=0.2, use_arm_force=use)
        ctrl = mpc.MpcController(params, true)
        runs[use] = rover_loop.closed_loop(ctrl.step, true, geo_at, np.zeros(2), 500, params.sample_time, params.mu,
                                           moment=ramp)
    held = runs[True]
    assert np.abs(held.x[:, 0]).max() < 0.01 and abs(held.x[-1, 0]) < 1e-4
    assert np.abs(held.u[-100:, 1:]) == pytest.approx(0.9 * 0.3, abs=1e-4)   # OSQP tolerance; the target's wheel share
    ratio = true.pipe_radius / true.wheel_radius
    assert ratio * held.u[-1, 1:].sum() + geo_at(0.0).L * held.u[-1, 0] == pytest.approx(3.0, rel=1e-3)
    assert np.abs(runs[False].x[:, 0]).max() > 0.35
