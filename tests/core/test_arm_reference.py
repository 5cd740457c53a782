"""Whole-arm reference (piperack.core.arm_reference): the reference itself on the Case-2 plan, the
paper's infeasible gap timing, and the whole Case-2 plan in closed loop on a perfect-model plant
(Pinocchio forward dynamics at 1 kHz, controller at 100 Hz, rover fixed at its standing pose)."""
import math

import numpy as np
import pinocchio as pin
import pytest

from piperack import resources
from piperack.core import config
from piperack.core import model as rm
from piperack.core.arm_params import ArmReferenceParams, HybridParams
from piperack.core.arm_reference import (
    ArmReferenceError,
    balanced_rover,
    build_arm_reference,
    build_for_balanced_rover,
    constraint_rows,
    contact_travel,
)
from piperack.core.avoidance import AvoidanceParams, build_skeleton, clearances
from piperack.core.case2 import plan_case2
from piperack.core.hybrid_control import HybridController, HybridState
from piperack.core.params import PipeParams
from piperack.core.stabilization_task import StabilizationRequest

SCENARIO = resources.config_path('case2_inspection.yaml')
CONTROL_DT = 0.01
PLANT_SUBSTEPS = 10
D0 = AvoidanceParams().d0


@pytest.fixture(scope='module')
def robot():
    return rm.load_robot_model()


@pytest.fixture(scope='module')
def plan(robot):
    """The scenario's plan with the probe's final roll about its axis undone: these tests hold the rover
    at the plan's start placement (theta_0, roll -0.2214 rad) throughout, not where the MPC holds it,
    and there the rolled inspection pose puts arm_joint_3, 19 and 20 on their limits (final error
    1.9 mm).  The scenario's own reference (balanced rover, contact stage) is tested further down."""
    return plan_case2(SCENARIO, {'final_pose.probe_roll': 0.0}, model=robot)


def plan_ticks(plan):
    """Control ticks up to the end of the plan (its end rounded up to the tick grid)."""
    return int(math.ceil(plan.duration / CONTROL_DT - 1e-9))


def build(robot, plan, **overrides):
    return build_arm_reference(robot, plan.config.description.rack, plan.rover_pose, plan,
                               plan.trajectory.start_time, plan.trajectory.end_time,
                               np.array(rm.REST_CONFIGURATION), ArmReferenceParams(**overrides))


@pytest.fixture(scope='module')
def reference(robot, plan):
    return build(robot, plan)


def true_clearances(robot, plan, q):
    """(min link-pipe, min link-link clearance) by forward kinematics, independent of the builder."""
    data = robot.arm.createData()
    sk = build_skeleton(robot.arm, AvoidanceParams())
    rack = plan.config.description.rack
    T_sw = plan.rover_pose.inverse()
    pipes = np.array([T_sw.act(np.array([0.0, *p.center]))[1:] for p in (rack.support, rack.inspected)])
    pin.computeJointJacobians(robot.arm, data, q)
    pin.updateFramePlacements(robot.arm, data)
    c = clearances(data, data.oMf[robot.ee_frame].translation, sk, pipes,
                   np.array([rack.support.radius, rack.inspected.radius]))
    return float(np.min(c.pipe_distance)), float(np.min(c.self_distance))


def test_reference_respects_limits_and_clearances_and_reaches_the_pose(robot, plan, reference):
    ref = reference
    assert ref.q.shape == (plan_ticks(plan) + 1, robot.n)
    assert np.all(np.abs(ref.dq) <= 1.57 + 1e-4)
    assert np.all(np.abs(np.diff(ref.dq, axis=0)) <= 10.0 * CONTROL_DT + 1e-9)   # no tick needed the fallback
    assert np.all(ref.q >= robot.lower - 1e-9) and np.all(ref.q <= robot.upper + 1e-9)
    assert np.allclose(np.diff(ref.q, axis=0), ref.dq[:-1] * CONTROL_DT)     # q' is what moves q
    worst = np.array([true_clearances(robot, plan, q) for q in ref.q])
    print(f'\nreference: min link-pipe {worst[:, 0].min():.4f} m, min link-link {worst[:, 1].min():.4f} m, '
          f'max |dq| {np.abs(ref.dq).max():.3f} rad/s, final error {ref.final_position_error:.2e} m / '
          f'{ref.final_orientation_error:.2e} rad, max on the way {ref.max_position_error:.4f} m / '
          f'{ref.max_orientation_error:.4f} rad')
    assert worst[:, 0].min() >= D0 and worst[:, 1].min() >= D0
    assert ref.min_pipe_distance == pytest.approx(worst[:, 0].min())
    T = plan.rover_pose * rm.ee_pose(robot, rm.create_data(robot), ref.q[-1])
    goal = plan.sample(plan.trajectory.end_time).pose
    assert np.linalg.norm(T.translation - goal.translation) < 1e-3
    assert np.linalg.norm(pin.log3(T.rotation.T @ goal.rotation)) < 0.01
    q, dq = ref.sample(ref.t0 + 2.5 * CONTROL_DT)
    assert np.allclose(q, ref.q[2] + 0.5 * CONTROL_DT * ref.dq[2]) and np.array_equal(dq, ref.dq[2])
    assert np.array_equal(ref.sample(1e3)[0], ref.q[-1]) and not ref.sample(1e3)[1].any()


def test_reference_is_deterministic(robot, plan, reference):
    again = build(robot, plan)
    assert np.array_equal(again.q, reference.q) and np.array_equal(again.dq, reference.dq)


def test_the_papers_gap_timing_is_infeasible_and_says_why(robot):
    """The paper's 1 s + 1 s through the gap: joints at their 1.57 rad/s limit, the E-E falls behind."""
    paper = plan_case2(resources.config_path('case2_inspection.yaml'), {'timing.mode': 'given'}, model=robot)
    with pytest.raises(ArmReferenceError, match=r't = 6\.\d+ s: the arm cannot follow the plan.*velocity limit '
                                                r'of arm_joint_\d+'):
        build_arm_reference(robot, paper.config.description.rack, paper.rover_pose, paper, 6.0, 7.0,
                            _unfolded(robot, paper))


def _unfolded(robot, plan):
    """The first inspection configuration, where the paper's plan is at t = 6 s."""
    q = np.array(rm.REST_CONFIGURATION)
    q[1] = np.pi / 2
    assert (plan.rover_pose * rm.ee_pose(robot, rm.create_data(robot), q)).isApprox(plan.sample(6.0).pose, 1e-9)
    return q


# ---------------------------------------------------------------- the scenario's reference, contact stage

def scenario_reference(robot, probe_roll=None):
    """What the arm controller node builds for the scenario: its ``arm_reference`` section, the balanced
    rover, from the rest configuration (``probe_roll`` overrides the plan's final roll)."""
    overrides = None if probe_roll is None else {'final_pose.probe_roll': probe_roll}
    p = plan_case2(SCENARIO, overrides, model=robot)
    params = config.load(ArmReferenceParams, SCENARIO, 'arm_controller_node', 'arm_reference')
    d = p.config.description
    ref = build_for_balanced_rover(robot, d.robot.rover, d.rack, p, 0.0, p.duration, np.array(rm.REST_CONFIGURATION),
                                   p.config.scenario.initial_theta, params)
    return p, params, ref


def inspected_pipe_clearances(robot, p, ref, k):
    """(clearance of every segment to the inspected pipe (m,), tip-surface distance) at tick k, by forward
    kinematics with the balanced placement the reference assumed."""
    d = p.config.description
    place = balanced_rover(robot, d.robot.rover, d.rack, p.config.scenario.initial_theta,
                           ArmReferenceParams().rover_settle_s)
    T_ws = place(k * CONTROL_DT, ref.q[k])
    data = robot.arm.createData()
    pin.computeJointJacobians(robot.arm, data, ref.q[k])
    pin.updateFramePlacements(robot.arm, data)
    tip = data.oMf[robot.ee_frame].translation
    T_sw = T_ws.inverse()
    rack = d.rack
    pipes = np.array([T_sw.act(np.array([0.0, *pp.center]))[1:] for pp in (rack.support, rack.inspected)])
    c = clearances(data, tip, build_skeleton(robot.arm, AvoidanceParams()), pipes,
                   np.array([rack.support.radius, rack.inspected.radius]))
    gap = np.linalg.norm(T_ws.act(tip)[1:] - np.array(rack.inspected.center)) - rack.inspected.radius
    return c.pipe_distance[:, 1], float(gap)


@pytest.fixture(scope='module')
def scenario(robot):
    return scenario_reference(robot)


def test_contact_travel_is_the_distance_along_the_probe_axis_to_the_pipe_surface():
    pipe = PipeParams(center=(-1.71, 2.0276), radius=0.1368)
    below = pin.SE3(pin.exp3(np.array([0.0, 0.0, -0.6])), np.array([0.05, -1.71, 2.0276 - 0.1368 - 0.01]))
    assert contact_travel(below, pipe) == pytest.approx(0.01, abs=1e-12)   # the roll about the axis: no effect
    R = pin.exp3(np.array([0.3, 0.0, 0.0]))                                # tilted, aimed at the axis
    assert contact_travel(pin.SE3(R, np.array([0.0, *pipe.center]) - 0.1568 * R[:, 2]), pipe) == pytest.approx(0.02)
    with pytest.raises(ArmReferenceError, match='does not point at the inspected pipe'):
        contact_travel(pin.SE3(pin.exp3(np.array([np.pi, 0.0, 0.0])), below.translation), pipe)


def test_the_scenarios_reference_takes_the_probe_onto_pipe_2_with_the_wrist_clear(robot, scenario):
    """The node's reference: the plan, then the contact stage (the probe the standoff up onto pipe 2),
    within every limit, every clearance >= the contact stage's safe distance, the wrist included."""
    p, params, ref = scenario
    n_plan = plan_ticks(p)
    assert params.contact_s == 1.0 and len(ref.q) == int(math.ceil((p.duration + 1.0) / CONTROL_DT - 1e-9)) + 1
    assert np.all(np.abs(ref.dq) <= 1.57 + 1e-4)
    assert np.all(np.abs(np.diff(ref.dq, axis=0)) <= 10.0 * CONTROL_DT + 1e-9)
    assert np.all(ref.q >= robot.lower - 1e-9) and np.all(ref.q <= robot.upper + 1e-9)
    assert ref.contact_travel == pytest.approx(0.01, abs=1e-9)           # the planner's standoff
    assert ref.final_position_error < 1e-4 and ref.final_orientation_error < 1e-4   # at the end of the plan
    standoff, gap_0 = inspected_pipe_clearances(robot, p, ref, n_plan)
    contact, gap_1 = inspected_pipe_clearances(robot, p, ref, len(ref.q) - 1)
    wrist = int(np.flatnonzero(np.isfinite(contact))[-1])                 # arm_link_19, next to the exempt links
    print(f'\nscenario reference: arm_link_19 - pipe 2 {standoff[wrist]:.4f} m at the standoff ({gap_0:.4f} m), '
          f'{contact[wrist]:.4f} m in contact ({gap_1:.4f} m); min link-pipe {ref.min_pipe_distance:.4f} m, '
          f'link-link {ref.min_self_distance:.4f} m')
    assert gap_0 == pytest.approx(0.01, abs=1e-4) and abs(gap_1) < 1e-3
    assert contact[wrist] >= params.contact_safe_distance - 2e-4 and ref.min_pipe_distance >= D0
    assert ref.min_self_distance >= params.safe_distance - 2e-4
    # the E-E task holds the pose of the end of the plan: along the probe z the force controller moves it
    held, later = ref.ee_sample(ref.contact_from), ref.ee_sample(ref.contact_from + 0.5)
    assert ref.contact_from == pytest.approx(n_plan * CONTROL_DT)
    assert later.pose.isApprox(held.pose, 1e-12) and not later.twist.any() and not held.twist.any()
    assert np.linalg.norm(held.pose.translation - p.sample(p.duration).pose.translation) < 1e-4


def test_the_wrist_clearance_is_set_by_the_probe_pose_alone(robot, scenario):
    """Joints 3-20 are parallel (a planar coil) and joint 21 pitches out of its plane, so the probe's
    pose fixes arm_joint_20, the end of arm_link_19: that link's clearance to pipe 2 has no null-space
    component (only the probe's pose, the planner's, can change it)."""
    p, _, ref = scenario
    q = ref.q[-1]
    data = robot.arm.createData()
    pin.computeJointJacobians(robot.arm, data, q)
    pin.updateFramePlacements(robot.arm, data)
    J = pin.getFrameJacobian(robot.arm, data, robot.ee_frame, pin.LOCAL)
    d = p.config.description
    T_sw = balanced_rover(robot, d.robot.rover, d.rack, p.config.scenario.initial_theta, 3.0)(
        (len(ref.q) - 1) * CONTROL_DT, q).inverse()
    pipes = np.array([T_sw.act(np.array([0.0, *pp.center]))[1:] for pp in (d.rack.support, d.rack.inspected)])
    sk = build_skeleton(robot.arm, AvoidanceParams())
    c = clearances(data, data.oMf[robot.ee_frame].translation, sk, pipes,
                   np.array([d.rack.support.radius, d.rack.inspected.radius]))
    g = c.pipe_gradient[list(sk.seg_joint).index(19), 1]
    null = np.eye(robot.n) - np.linalg.pinv(J) @ J
    assert np.linalg.norm(g) > 0.5 and np.linalg.norm(null @ g) < 1e-9 * np.linalg.norm(g)


def test_without_the_probe_roll_the_wrist_stops_the_probe_short_of_pipe_2(robot):
    """The decision's counterfactual: with the probe's x axis along the pipe (roll 0) the wrist sits
    0.0537 m below the tip, so arm_link_19's clearance to pipe 2 falls with the probe's travel; the
    contact stage's clearance row stops the reference short of the surface."""
    p, params, ref = scenario_reference(robot, probe_roll=0.0)
    standoff, _ = inspected_pipe_clearances(robot, p, ref, plan_ticks(p))
    contact, gap = inspected_pipe_clearances(robot, p, ref, len(ref.q) - 1)
    wrist = int(np.flatnonzero(np.isfinite(contact))[-1])
    print(f'\nwithout the roll: arm_link_19 - pipe 2 {standoff[wrist]:.4f} m at the standoff, the probe stops '
          f'{gap:.4f} m short with it at {contact[wrist]:.4f} m')
    assert standoff[wrist] - 0.01 < D0                 # followed rigidly onto the pipe, it would pass d0
    assert gap > 0.004 and contact[wrist] == pytest.approx(params.contact_safe_distance, abs=2e-4)


def test_contact_stage_parameters_are_checked():
    with pytest.raises(ValueError, match='contact_safe_distance'):
        ArmReferenceParams(contact_s=1.0, contact_safe_distance=0.04).validate()
    ArmReferenceParams(contact_s=0.0, contact_safe_distance=0.04).validate()   # unused without the stage
    with pytest.raises(ValueError, match='contact_s'):
        ArmReferenceParams(contact_s=-1.0).validate()


def test_a_start_inside_a_clearance_is_rejected(robot, plan):
    q = np.r_[0.0, 0.0, np.full(robot.n - 2, 1.05)]   # every coil joint at its limit: the coil overlaps
    with pytest.raises(ArmReferenceError, match=r't = 0\.000 s: clearance arm_link_\d+ - arm_link_\d+ is '
                                                r'-0\.0550 m, below d0 = 0\.03 m at the initial configuration'):
        build_arm_reference(robot, plan.config.description.rack, plan.rover_pose, plan, 0.0, 0.1, q)


def test_constraint_names_cover_every_row(robot):
    sk = build_skeleton(robot.arm, AvoidanceParams())
    rows = constraint_rows(robot, sk)
    assert len(rows) == robot.n + 2 * len(sk.seg_joint) + len(sk.pair_a)
    assert str(rows[robot.n]) == 'clearance arm_link_2 - support_pipe'
    assert rows[robot.n].pair == ('arm_link_2', 'support_pipe') and str(rows[0]) == robot.joint_names[0]


# ---------------------------------------------------------------- the whole plan in closed loop

def simulate(robot, plan, posture, duration, params=HybridParams()):
    roll = float(pin.rpy.matrixToRpy(plan.rover_pose.rotation)[0])
    desc = plan.config.description
    ctl = HybridController(robot, desc.robot.rover, desc.rack, params, posture=posture)
    q, dq, state = np.array(rm.REST_CONFIGURATION), np.zeros(robot.n), HybridState()
    plant = robot.arm.createData()
    h = CONTROL_DT / PLANT_SUBSTEPS
    log = {k: [] for k in ('pos', 'rot', 'pipe', 'self')}
    for k in range(int(round(duration / CONTROL_DT)) + 1):
        t = plan.trajectory.start_time + k * CONTROL_DT
        sample = plan.sample(t) if posture is None else posture.ee_sample(t)
        out = ctl.step(state, q, dq, roll, 0.0, sample, 0.0, StabilizationRequest(), np.zeros(6))
        state, d = out.state, out.diagnostics
        for key, v in (('pos', d.ee_pos_err), ('rot', d.ee_rot_err), ('pipe', d.min_obstacle_distance),
                       ('self', d.min_self_distance)):
            log[key].append(v)
        robot.arm.gravity.linear = rm.gravity_in_rover_frame(roll)
        for _ in range(PLANT_SUBSTEPS):
            dq = dq + h * pin.aba(robot.arm, plant, q, dq, out.tau)
            q = q + h * dq
    T = plan.rover_pose * rm.ee_pose(robot, rm.create_data(robot), q)
    goal = plan.sample(plan.trajectory.end_time).pose
    return (float(np.linalg.norm(T.translation - goal.translation)),
            float(np.linalg.norm(pin.log3(T.rotation.T @ goal.rotation))), {k: np.array(v) for k, v in log.items()})


def test_closed_loop_executes_the_whole_case2_plan(robot, plan, reference):
    e_p, e_r, log = simulate(robot, plan, reference, plan.duration)
    print(f'\nclosed loop, whole Case-2 plan ({plan.duration:.3f} s): final {e_p:.2e} m / {e_r:.2e} rad, max '
          f'tracking {log["pos"].max():.2e} m / {log["rot"].max():.2e} rad, min link-pipe '
          f'{log["pipe"].min():.4f} m, min link-link {log["self"].min():.4f} m')
    assert e_p < 2e-3 and e_r < 0.01
    assert log['pipe'].min() >= D0 and log['self'].min() >= D0


def test_without_the_reference_the_gap_is_not_executed(robot, plan):
    """The same plan with only the E-E task and avoidance in the null space (the state before this
    module) leaves the clearances or the pose on the way through the gap."""
    e_p, e_r, log = simulate(robot, plan, None, plan.durations[0] + plan.durations[1])
    print(f'\nwithout the reference: min link-pipe {log["pipe"].min():.4f} m, min link-link '
          f'{log["self"].min():.4f} m, max tracking {log["pos"].max():.3f} m')
    assert log['pipe'].min() < D0 or log['self'].min() < D0 or log['pos'].max() > 0.01


def test_posture_and_rover_task_leave_the_higher_priorities_unchanged(robot, plan, reference):
    """The posture task (priority 3) does not change the E-E acceleration nor sigma'' (priority 2); the
    rover task with a reference integrates the MPC's request into its offset."""
    from piperack.core.stabilization_task import arm_moment
    roll = float(pin.rpy.matrixToRpy(plan.rover_pose.rotation)[0])
    desc = plan.config.description
    t = 7.0
    q = reference.sample(t)[0] + np.random.default_rng(3).uniform(-0.02, 0.02, robot.n)
    dq = np.random.default_rng(4).uniform(-0.2, 0.2, robot.n)
    args = (HybridState(moment_offset=0.05), q, dq, roll, 0.0, reference.ee_sample(t), 0.0,
            StabilizationRequest(moment=0.3), np.zeros(6))
    with_ref = HybridController(robot, desc.robot.rover, desc.rack, posture=reference).step(*args)
    plain = HybridController(robot, desc.robot.rover, desc.rack, posture=None)
    bare = HybridController(robot, desc.robot.rover, desc.rack,
                            HybridParams(null_damping=0.0, posture_k_p=0.0), posture=reference).step(*args)
    assert with_ref.state.moment_offset == bare.state.moment_offset
    diff = with_ref.ddq - bare.ddq
    assert np.linalg.norm(diff) > 1e-1 and 'posture' in with_ref.diagnostics.active_tasks
    data = rm.create_data(robot)
    J = rm.body_jacobian(robot, data, q)
    rm._set_gravity(robot, data, roll)
    am = arm_moment(robot.arm, data.arm, q, dq, plain.pipes_in_rover_frame(roll)[0])
    assert np.abs(J @ diff).max() < 1e-9 * np.abs(diff).max()
    assert abs(am.J_sigma @ diff) < 1e-9 * np.abs(diff).max()
    assert with_ref.state.moment_offset == pytest.approx(0.05 + 1.0 * 0.3 * CONTROL_DT)
    assert plain.step(*args).state.moment_offset == 0.05       # no reference: the plain rate task


def test_balanced_rover_starts_where_the_plan_does_and_ends_balanced(robot, plan):
    from piperack.core import geometry
    from piperack.core.arm_reference import balanced_rover
    desc = plan.config.description
    place = balanced_rover(robot, desc.robot.rover, desc.rack, plan.config.scenario.initial_theta, 3.0)
    q0 = np.array(rm.REST_CONFIGURATION)
    assert place(0.0, q0).isApprox(plan.rover_pose, 1e-12)
    q = np.array(rm.REST_CONFIGURATION)
    q[1] = np.pi / 2
    T = place(3.0, q)
    com = T.act(rm.robot_com(robot, rm.create_data(robot), q))
    assert geometry.com_angle(com[1:], np.array(desc.rack.support.center)) == pytest.approx(0.0, abs=1e-12)
    assert place(1.5, q).rotation[2, 1] != pytest.approx(T.rotation[2, 1])      # still rolling at 1.5 s


def test_friction_feed_forward_follows_the_reference_motion(robot, plan, reference):
    roll = float(pin.rpy.matrixToRpy(plan.rover_pose.rotation)[0])
    desc = plan.config.description
    t = 5.0
    q, dq_ref = reference.sample(t)
    args = (HybridState(), q, dq_ref, roll, 0.0, reference.ee_sample(t), 0.0, StabilizationRequest(), np.zeros(6))
    plain = HybridController(robot, desc.robot.rover, desc.rack, posture=reference).step(*args)
    comp = HybridController(robot, desc.robot.rover, desc.rack, HybridParams(friction_compensation=0.05),
                            posture=reference).step(*args)
    assert np.abs(dq_ref).max() > 0.1 and not comp.diagnostics.saturated
    assert np.allclose(comp.tau - plain.tau, 0.05 * np.tanh(dq_ref / 0.01), atol=1e-12)
