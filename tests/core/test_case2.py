"""The Case-2 plan from config/case2_inspection.yaml: safe, reachable, timed as in the paper."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from piperack import resources
from piperack.cli.model_cmd import REST_CONFIGURATION
from piperack.core import geometry
from piperack.core import model as rm
from piperack.core.case2 import load_case2_config, plan_case2, plan_to_json, probe_clearance, reach_margin
from piperack.core.config import ConfigError
from piperack.core.planner import PlanningError
from piperack.core.time_law import SampledTrajectory, samples_from_arrays, samples_to_arrays

SCENARIO = resources.config_path('case2_inspection.yaml')


@pytest.fixture(scope='module')
def model():
    return rm.load_robot_model()


@pytest.fixture(scope='module')
def plan(model):
    # the paper's timing (6 s + 5 s); the scenario file itself uses `limits` (docs/ARM_REFERENCE.md)
    return plan_case2(SCENARIO, {'timing.mode': 'given'}, model=model)


def test_scenario_file_values():
    cfg = load_case2_config(SCENARIO)
    assert cfg.scenario.initial_theta == -0.1745
    assert isinstance(cfg.scenario.seed, int)
    p = cfg.node.planner
    assert p.grid.resolution == 0.05 and p.grid.shape == (40, 40) and p.grid.connectivity == 4
    assert p.inflation == pytest.approx(0.0375)
    t = cfg.node.timing
    assert t.mode == 'limits'   # the paper's 1 s + 1 s through the gap exceeds the joint speed limit
    assert t.unfold_s == 6.0 and t.path_s + t.approach_s + t.hold_s == pytest.approx(5.0)
    assert cfg.scenario.force_reference.levels_N == (3.0, 6.0, 9.0)
    assert cfg.node.final_pose.probe_roll == -0.6   # the wrist clears pipe 2 in contact (docs/ARM_REFERENCE.md)


def test_the_scenarios_force_ramps_start_after_its_motion(model):
    scenario = plan_case2(SCENARIO, model=model)
    assert scenario.duration == pytest.approx(12.752, abs=1e-3)
    assert scenario.duration < scenario.force.ramp_start_s[0]


def test_timing_is_six_plus_five_seconds(plan):
    assert plan.duration == pytest.approx(11.0)
    assert plan.durations == pytest.approx((6.0, 1.0, 1.0, 1.5))   # paper: 6 s, 1 s + 1 s, 1.5 s, hold
    assert plan.hold_s == 1.5
    assert plan.trajectory.times[1] == pytest.approx(6.0)


def test_endpoints_are_the_forward_kinematics_poses(plan, model):
    data = rm.create_data(model)
    q = np.array(REST_CONFIGURATION)
    desc = load_case2_config(SCENARIO).description
    roll = geometry.roll_for_theta(desc.robot.rover, desc.rack.support, rm.robot_com(model, data, q), -0.1745)
    o = geometry.standing_pose(desc.robot.rover, desc.rack.support, roll)
    T_s = pin.SE3(rm.rover_rotation(roll), np.array([0.0, *o]))
    assert plan.sample(0.0).pose.isApprox(T_s * rm.ee_pose(model, data, q), 1e-12)
    q[1] = math.pi / 2
    assert plan.sample(6.0).pose.isApprox(T_s * rm.ee_pose(model, data, q), 1e-12)
    # the rover CoM angle is the scenario's theta_0
    assert geometry.com_angle(o + geometry.rotate(roll, rm.robot_com(model, data, np.array(REST_CONFIGURATION))[1:]),
                              desc.rack.support.center) == pytest.approx(-0.1745)


def test_final_pose_under_the_inspected_pipe_pointing_up(plan):
    end = plan.sample(plan.duration).pose
    yc, zc = -1.71, 2.0276
    np.testing.assert_allclose(end.translation[1:], (yc, zc - 0.1368 - 0.01), atol=1e-12)
    np.testing.assert_allclose(end.rotation[:, 2], (0.0, 0.0, 1.0), atol=1e-12)
    hold = plan.sample(plan.duration - 0.7)
    assert hold.pose.isApprox(end, 1e-12) and np.allclose(hold.twist, 0.0, atol=1e-15)   # log3(R^T R) ~ 1e-17


def test_probe_roll_turns_the_inspection_pose_about_the_probe_axis_on_the_approach_only(model):
    base = plan_case2(SCENARIO, {'final_pose.probe_roll': 0.0}, model=model)
    rolled = plan_case2(SCENARIO, {'final_pose.probe_roll': -0.6}, model=model)
    end0, end = base.sample(base.duration).pose, rolled.sample(rolled.duration).pose
    np.testing.assert_allclose(end.translation, end0.translation, atol=1e-12)
    np.testing.assert_allclose(end.rotation, end0.rotation @ pin.exp3(np.array([0.0, 0.0, -0.6])), atol=1e-12)
    np.testing.assert_allclose(end.rotation[:, 2], (0.0, 0.0, 1.0), atol=1e-12)   # still probing straight up
    # every knot up to the approach point (the last two are the inspection pose and its hold) is unchanged
    assert len(base.trajectory.poses) == len(rolled.trajectory.poses)
    assert all(a.isApprox(b, 1e-12) for a, b in zip(base.trajectory.poses[:-2], rolled.trajectory.poses[:-2]))
    assert not base.trajectory.poses[-2].isApprox(rolled.trajectory.poses[-2], 1e-6)


def test_last_segment_approaches_from_below(plan):
    t0, t1 = plan.trajectory.times[-3], plan.trajectory.times[-2]
    a, b = plan.sample(t0).pose.translation, plan.sample(t1).pose.translation
    d = b - a
    assert d[2] == pytest.approx(0.10) and np.allclose(d[:2], 0.0, atol=1e-12)
    for t in np.linspace(t0 + 0.01, t1 - 0.01, 20):
        assert plan.sample(t).twist[2] > 0.0


def test_sagittal_motion_at_constant_x_through_the_gap(plan):
    xs = [plan.sample(t).pose.translation[0] for t in np.linspace(6.0, plan.duration, 200)]
    assert np.ptp(xs) < 1e-12 and xs[0] == pytest.approx(plan.plane_x)
    assert len(plan.path.waypoints) == 3
    gap_point = plan.path.waypoints[1]
    assert -1.71 < gap_point[0] < -1.23 and gap_point[1] < 2.0276 - 0.1368


def test_probe_tip_keeps_the_safety_margin_from_both_true_pipes(plan):
    clearance, when = probe_clearance(plan, dt=0.002)
    assert clearance >= 0.01 - 1e-12
    assert when == pytest.approx(plan.trajectory.times[-2], abs=0.01)   # reached only at the goal
    for name in ('support_pipe', 'inspected_pipe'):
        pipe = next(o for o in plan.obstacles if o.name == name)
        d = min(pipe.distance(plan.sample(t).pose.translation[1:]) for t in np.linspace(0, 11, 2201))
        assert d >= 0.01 - 1e-12


def test_probe_tip_stays_within_reach(plan):
    margin, _ = reach_margin(plan, dt=0.005)
    assert margin > 0.0
    assert plan.reach == pytest.approx(1.1255, abs=1e-3)


def test_probe_turns_monotonically_from_down_to_up(plan):
    # probing axis z: down-ish at the first inspection pose, up at the end, sweeping through -y.
    z_axes = [plan.sample(t).pose.rotation[:, 2] for t in np.linspace(6.0, 9.5, 36)]
    assert z_axes[0][2] < -0.9 and z_axes[-1][2] == pytest.approx(1.0)
    assert all(b[2] >= a[2] - 1e-12 for a, b in zip(z_axes, z_axes[1:]))
    assert min(z[1] for z in z_axes) < -0.9


def test_dense_transport_for_the_node(plan):
    samples = plan.samples()
    assert len(samples) == 1101
    rebuilt = SampledTrajectory(tuple(samples_from_arrays(samples_to_arrays(samples))))
    for t in (0.0, 3.21, 6.5, 8.73, 10.0):
        got, exact = rebuilt.sample(t), plan.sample(t)
        assert got.pose.isApprox(exact.pose, 1e-12)
        np.testing.assert_allclose(got.acceleration, exact.acceleration, atol=1e-12)


def test_force_reference_of_the_scenario(plan):
    assert plan.force_reference(5.0) == 0.0
    assert plan.force_reference(20.0) == pytest.approx(3.0)
    assert plan.force_reference(50.0) == pytest.approx(9.0)


def test_limits_mode_respects_speed_limit(model):
    p = plan_case2(SCENARIO, {'timing.mode': 'limits', 'timing.limits.max_speed': 0.1}, model=model)
    assert p.durations != pytest.approx((6.0, 1.0, 1.0, 1.5))
    speed = max(np.linalg.norm(p.sample(t).twist[:3]) for t in np.linspace(0, p.duration, 2001))
    assert speed <= 0.1 + 1e-9


def test_eight_connected_and_extra_obstacle_blocking_the_gap(model):
    gap = {'planner.extra_obstacles.gap_plug.shape': 'rectangle',
           'planner.extra_obstacles.gap_plug.lower': [-1.6, 1.9],
           'planner.extra_obstacles.gap_plug.upper': [-1.35, 2.1],
           'planner.grid.connectivity': 8}
    p = plan_case2(SCENARIO, gap, model=model)
    assert any(o.name == 'gap_plug' for o in p.obstacles)
    assert min(w[0] for w in p.path.waypoints) < -1.71 - 0.1743    # around the far side of pipe 2
    assert probe_clearance(p, dt=0.005)[0] >= 0.01 - 1e-12
    assert plan_to_json(p)['grid']['connectivity'] == 8


def test_no_path_raises_planning_error(model):
    wall = {'planner.extra_obstacles.wall.shape': 'rectangle',
            'planner.extra_obstacles.wall.lower': [-2.3, 2.2], 'planner.extra_obstacles.wall.upper': [-0.1, 2.25]}
    with pytest.raises(PlanningError, match='no path'):
        plan_case2(SCENARIO, wall, model=model)


def _circle(name, y, z, r):
    key = f'planner.extra_obstacles.{name}'
    return {f'{key}.shape': 'circle', f'{key}.center': [y, z], f'{key}.radius': r}


def test_unplanned_segments_are_checked_too(model):
    with pytest.raises(PlanningError, match=r'unfold segment from the rest pose .* passes -0\.0100 m from "lamp"'):
        plan_case2(SCENARIO, _circle('lamp', -1.4855, 2.462, 0.01), model=model)
    with pytest.raises(PlanningError, match=r'approach segment .* passes -?0\.0030 m from "sensor"'):
        plan_case2(SCENARIO, _circle('sensor', -1.71, 1.865, 0.003), model=model)


def test_bad_keys_name_key_and_file(model):
    with pytest.raises(ConfigError, match=r'case2_inspection.yaml: planner_node.planner.grid.resolutoin: unknown key'):
        plan_case2(SCENARIO, {'planner.grid.resolutoin': 0.1}, model=model)
    with pytest.raises(ConfigError, match=r'scenario.initial_theta: expected a number'):
        load_case2_config(SCENARIO, {'scenario.initial_theta': 'minus ten degrees'})
