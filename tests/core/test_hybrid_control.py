"""Hybrid motion/force control (Sec. 7, eqs. 11-17): unit properties and closed loops on a perfect-model
plant (Pinocchio forward dynamics, rover fixed), without ROS."""
import dataclasses
import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import cho_factor, cho_solve

from piperack.core import model as rm
from piperack.core.arm_params import BarrierParams, HybridParams, StabilizationParams, load_hybrid_params
from piperack.core.arm_reference import ArmReference, rover_pose
from piperack.core.avoidance import avoidance_torques
from piperack.core.config import ConfigError
from piperack.core.hybrid_control import (
    HybridController,
    HybridState,
    cosine_step,
    selection_matrix,
)
from piperack.core.model import REST_CONFIGURATION
from piperack.core.params import RackParams, RoverParams
from piperack.core.redundancy import damped_task_inverse, null_space_projector
from piperack.core.stabilization_task import (
    StabilizationRequest,
    arm_moment,
    contact_force_change,
    pressing_lever,
    stabilization_acceleration,
)
from piperack.core.trajectory import TrajectorySample

CONTROL_DT = 0.01
PLANT_SUBSTEPS = 10
CONTACT_STIFFNESS = 3000.0   # N/m
CONTACT_DAMPING = 20.0       # N s/m


def quintic(tau: float) -> tuple[float, float, float]:
    tau = min(max(tau, 0.0), 1.0)
    return (10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5, 30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4,
            60 * tau - 180 * tau ** 2 + 120 * tau ** 3)


class QuinticPath:
    """Rest-to-rest rectilinear SE(3) segments with a quintic time law, in S (test reference only)."""

    def __init__(self, poses, durations):
        self.poses, self.durations = poses, durations
        self.knots = np.concatenate([[0.0], np.cumsum(durations)])

    def sample(self, t: float) -> TrajectorySample:
        k = int(np.clip(np.searchsorted(self.knots, t, side='right') - 1, 0, len(self.durations) - 1))
        A, B, T = self.poses[k], self.poses[k + 1], self.durations[k]
        s, ds, dds = quintic((t - self.knots[k]) / T)
        dp = B.translation - A.translation
        psi = pin.log3(A.rotation.T @ B.rotation)
        pose = pin.SE3(A.rotation @ pin.exp3(s * psi), A.translation + s * dp)
        w = A.rotation @ psi
        return TrajectorySample(t, pose, np.concatenate([dp * ds / T, w * ds / T]),
                                np.concatenate([dp * dds / T ** 2, w * dds / T ** 2]), 'rover')


def first_inspection_configuration() -> np.ndarray:
    q = np.array(REST_CONFIGURATION)
    q[1] = math.pi / 2
    return q


@pytest.fixture(scope='module')
def robot():
    return rm.load_robot_model()


def test_paper_gains_are_the_defaults_and_config_is_strict(tmp_path):
    p = HybridParams()
    assert (p.k_p, p.k_d, p.k_pf, p.k_if) == (270.0, 35.0, 1.0, 3.0)
    assert (p.avoidance.k1_pipe, p.avoidance.k2_pipe, p.avoidance.k1_self, p.avoidance.k2_self) == (0.8, 0.8, 1.5, 35.0)
    assert (p.avoidance.d_start, p.avoidance.d0) == (0.164, 0.03)
    f = tmp_path / 'arm.yaml'
    f.write_text('arm_controller_node:\n  ros__parameters:\n    arm_controller:\n      k_p: 275.0\n'
                 '      torque_limit: 5.0\n      avoidance: {d0: 0.04}\n')
    got = load_hybrid_params(f)
    assert got.k_p == 275.0 and got.torque_limit == 5.0 and got.avoidance.d0 == 0.04 and got.k_d == 35.0
    f.write_text('arm_controller_node:\n  ros__parameters:\n    arm_controller:\n      kp: 1.0\n')
    with pytest.raises(ConfigError, match='kp'):
        load_hybrid_params(f)


def test_selection_matrix_and_cosine_step():
    P = selection_matrix(0.25)
    assert np.allclose(np.diag(P), [1, 1, 0.75, 1, 1, 1])      # [v; w]: probe z linear is element 2
    assert cosine_step(-0.01, 0.0, 0.02) == 1.0 and cosine_step(0.03, 0.0, 0.02) == 0.0
    d = np.linspace(-0.005, 0.025, 3001)
    lam = np.array([cosine_step(x, 0.0, 0.02) for x in d])
    assert np.max(np.abs(np.diff(lam))) < 2e-3 and np.all(np.diff(lam) <= 0.0)
    assert cosine_step(0.01, 0.0, 0.02) == pytest.approx(0.5)


def test_jdot_qdot_is_pinocchio_frame_acceleration(robot):
    m = robot
    data = m.arm.createData()
    rng = np.random.default_rng(1)
    q, dq = rng.uniform(-1, 1, m.n), rng.uniform(-1, 1, m.n)
    pin.forwardKinematics(m.arm, data, q, dq, np.zeros(m.n))
    pin.updateFramePlacements(m.arm, data)
    acc = pin.getFrameAcceleration(m.arm, data, m.ee_frame, pin.LOCAL).vector
    h = 1e-6
    Jp = pin.computeFrameJacobian(m.arm, data, q + h * dq, m.ee_frame, pin.LOCAL)
    Jm = pin.computeFrameJacobian(m.arm, data, q - h * dq, m.ee_frame, pin.LOCAL)
    assert np.allclose(acc, (Jp - Jm) @ dq / (2 * h), atol=1e-6)


def _step_inputs(m):
    q = first_inspection_configuration() + np.random.default_rng(9).uniform(-0.05, 0.05, m.n)
    dq = np.random.default_rng(10).uniform(-0.3, 0.3, m.n)
    T = rm.ee_pose(m, rm.create_data(m), q)
    ref = TrajectorySample(0.0, T * pin.exp6(pin.Motion(np.array([0.01, 0, 0.005, 0, 0.02, 0]))),
                           np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.1]), np.zeros(6), 'rover')
    return q, dq, ref


def test_lower_priorities_leave_the_ee_acceleration_and_priority_2_unchanged(robot):
    """J (q''_all - q''_motion) = 0: priorities 2 and 3 do not change the E-E acceleration; and the
    priority-3 part does not change sigma'' (the priority-2 task)."""
    m = robot
    q, dq, ref = _step_inputs(m)
    req = StabilizationRequest(moment=1.0)
    base = HybridParams()
    only_motion = replace(base, null_damping=0.0,
                          avoidance=replace(base.avoidance, k1_pipe=0.0, k1_self=0.0),
                          stabilization=replace(base.stabilization, enabled=False))
    no_avoid = replace(base, null_damping=0.0, avoidance=only_motion.avoidance)
    outs = {}
    for name, p in (('all', base), ('motion', only_motion), ('stab', no_avoid)):
        ctl = HybridController(m, RoverParams(), RackParams(), p)
        outs[name] = ctl.step(HybridState(), q, dq, 0.05, 0.0, ref, 0.0, req, np.zeros(6))
    d = rm.create_data(m)
    J = rm.body_jacobian(m, d, q)
    diff_all = outs['all'].ddq - outs['motion'].ddq
    diff_stab = outs['stab'].ddq - outs['motion'].ddq
    assert np.linalg.norm(diff_stab) > 1e-2 and np.linalg.norm(diff_all - diff_stab) > 1e-2
    assert np.abs(J @ diff_all).max() < 1e-9 * max(1.0, np.abs(diff_all).max())
    assert np.abs(J @ diff_stab).max() < 1e-9 * max(1.0, np.abs(diff_stab).max())
    rm._set_gravity(m, d, 0.05)
    ctl = HybridController(m, RoverParams(), RackParams())
    am = arm_moment(m.arm, d.arm, q, dq, ctl.pipes_in_rover_frame(0.05)[0])
    third = outs['all'].ddq - outs['stab'].ddq
    assert abs(am.J_sigma @ third) < 1e-9 * max(1.0, np.abs(third).max())


def test_step_is_deterministic_and_reports_diagnostics(robot):
    m = robot
    q, dq, ref = _step_inputs(m)
    ctl = HybridController(m, RoverParams(), RackParams())
    args = (HybridState(), q, dq, 0.0, 0.0, ref, 0.0, StabilizationRequest(), np.zeros(6))
    a = ctl.step(*args)
    ctl.step(HybridState(2.0, 0.5), q + 0.1, -dq, 0.1, 0.2, ref, 5.0, StabilizationRequest(1.0), np.ones(6))
    b = ctl.step(*args)
    assert np.array_equal(a.tau, b.tau) and a.diagnostics == b.diagnostics
    d = a.diagnostics
    assert d.active_tasks[:2] == ('motion', 'stabilization') and d.lam == 0.0
    assert d.cond_J > 1.0 and d.damping == 0.0 and np.isfinite(d.min_self_distance)


def test_step_leaves_the_shared_model_untouched():
    # Several users share one RobotModel (the node's gravity-compensation hold, the truth's clearances):
    # the step's gravity of the roll goes into the controller's own copy of the arm model, both ways.
    m = rm.load_robot_model()
    q, dq, ref = _step_inputs(m)
    args = (HybridState(), q, dq, 0.3, 0.1, ref, 2.0, StabilizationRequest(0.5), np.zeros(6))
    before = m.arm.gravity.linear.copy()
    a = HybridController(m, RoverParams(), RackParams()).step(*args)
    assert np.array_equal(m.arm.gravity.linear, before)
    m.arm.gravity.linear = np.array([1.0, 2.0, 3.0])        # someone else's gravity in the shared model
    b = HybridController(m, RoverParams(), RackParams()).step(*args)
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.ddq, b.ddq) and a.diagnostics == b.diagnostics


def test_anti_windup_freezes_the_integral_on_saturation_and_resets_it_off_contact(robot):
    m = robot
    q, dq, ref = _step_inputs(m)
    contact = dict(lambda_d_contact=1.0, lambda_d_free=2.0)     # lambda = 1 wherever the tip is
    args = (q, dq, 0.0, 0.0, ref, 3.0, StabilizationRequest(), np.zeros(6))
    clipped = HybridController(m, RoverParams(), RackParams(), HybridParams(torque_limit=0.01, **contact))
    out = clipped.step(HybridState(1.0, 1.0), *args)
    assert out.diagnostics.saturated and np.abs(out.tau).max() == pytest.approx(0.01)
    assert out.state.force_integral == 1.0 and out.diagnostics.lam == 1.0
    free = HybridController(m, RoverParams(), RackParams(), HybridParams(**contact)).step(HybridState(1.0, 1.0), *args)
    assert not free.diagnostics.saturated
    assert free.state.force_integral == pytest.approx(1.0 + 3.0 * 0.01)   # e_F = f_des - 0 for one period
    assert np.all(np.abs(free.tau) <= m.effort_limit)
    lost = HybridController(m, RoverParams(), RackParams()).step(HybridState(1.0, 1.0), *args)
    assert lost.diagnostics.lam == 0.0 and lost.state.force_integral == 0.0



def test_force_latch_holds_lambda_at_one_with_hysteresis(robot):
    # The tip is far from the inspected pipe (the distance alone gives lambda = 0): the measured pressing
    # force latches contact at contact_force_on and releases it only at contact_force_off.
    m = robot
    q, dq, ref = _step_inputs(m)
    ctl = HybridController(m, RoverParams(), RackParams(), HybridParams(contact_force_on=0.5, contact_force_off=0.1))

    def step(state, f):
        wrench = np.zeros(6)
        wrench[2] = -f                           # the pipe pushes on the probe along -z of B
        return ctl.step(state, q, dq, 0.0, 0.0, ref, 3.0, StabilizationRequest(), wrench)

    state = HybridState()
    lams, contacts = [], []
    for f in (0.0, 0.4, 0.6, 0.3, 0.15, 0.05, 0.3):
        out = step(state, f)
        state = out.state
        lams.append(out.diagnostics.lam)
        contacts.append(state.contact)
    assert contacts == [False, False, True, True, True, False, False]
    assert lams == [0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0]
    assert step(HybridState(), 0.6).diagnostics.surface_distance > 0.02
    unlatched = HybridController(m, RoverParams(), RackParams()).step(HybridState(), q, dq, 0.0, 0.0, ref, 3.0,
                                                                       StabilizationRequest(), -np.eye(6)[2])
    assert unlatched.diagnostics.lam == 0.0 and not unlatched.state.contact
    with pytest.raises(ValueError, match='contact_force'):
        HybridParams(contact_force_on=0.5, contact_force_off=0.5).validate()


def test_roll_filter_attenuates_roll_noise_and_follows_the_rate_without_lag(robot):
    ctl = HybridController(robot, RoverParams(), RackParams(), HybridParams(roll_filter=0.05))
    rng = np.random.default_rng(3)
    n, dt, rate = 2000, CONTROL_DT, 0.05
    true_roll = 0.1 + rate * dt * np.arange(n)           # a steady roll at 0.05 rad/s
    state, est = HybridState(), np.empty(n)
    for k in range(n):
        est[k] = ctl.filtered_roll(state, true_roll[k] + 0.01 * rng.standard_normal(), rate)
        state = replace(state, roll=est[k], roll_rate=rate)
    err = est[200:] - true_roll[200:]
    assert abs(err.mean()) < 1e-3                           # no lag behind the ramp
    assert err.std() < 0.01 * 0.2                           # sqrt(c / (2 - c)) = 0.16 of the noise
    assert HybridController(robot, RoverParams(), RackParams()).filtered_roll(state, 0.3, rate) == 0.3
    out = ctl.step(HybridState(), *_step_inputs(robot)[:2], 0.2, 0.0, _step_inputs(robot)[2], 0.0,
                   StabilizationRequest(), np.zeros(6))
    assert out.state.roll == 0.2 and out.diagnostics.roll == 0.2  # the first step takes the measured roll


# ---------------------------------------------------------------- closed loop on a perfect-model plant

def case2_like_path(m):
    """From the first inspection configuration down between the pipes, the probe turned to face the
    inspected pipe's side (0.03 m off its surface), a hold, then an approach to 2 mm inside it."""
    q0 = first_inspection_configuration()
    T0 = rm.ee_pose(m, rm.create_data(m), q0)
    ctl = HybridController(m, RoverParams(), RackParams())
    c2 = ctl.pipes_in_rover_frame(0.0)[1]
    R_side = pin.rpy.rpyToMatrix(-math.pi / 2, 0.0, 0.0) @ T0.rotation
    x = T0.translation[0]
    side = c2[1] + RackParams().inspected.radius
    poses = [T0, pin.SE3(T0.rotation, np.array([x, -0.24, -0.05])),
             pin.SE3(R_side, np.array([x, -0.27, c2[2]])),
             pin.SE3(R_side, np.array([x, side + 0.03, c2[2]])),
             pin.SE3(R_side, np.array([x, side + 0.03, c2[2]])),
             pin.SE3(R_side, np.array([x, side - 0.002, c2[2]]))]
    return q0, QuinticPath(poses, [1.0, 1.0, 1.5, 1.5, 1.0]), c2


def force_reference(t: float) -> float:
    """3 -> 6 -> 9 N through 0.5 s cosine ramps from t = 5.5 s (plateaus 2 s long)."""
    level = 0.0
    for start, lo, hi in ((5.5, 0.0, 3.0), (8.5, 3.0, 6.0), (11.0, 6.0, 9.0)):
        if t >= start:
            level = lo + (hi - lo) * quintic((t - start) / 0.5)[0]
    return level


def simulate(m, params: HybridParams = HybridParams(), duration: float = 13.5) -> dict[str, np.ndarray]:
    """The controller at 100 Hz on Pinocchio forward dynamics (1 kHz, semi-implicit Euler), rover fixed."""
    q, path, c2 = case2_like_path(m)
    # the pipe's side as a plane patch (tangent at the contact point, normal +y of S, 5 cm around it);
    # the reaction acts along the probe axis
    normal = np.array([0.0, 1.0, 0.0])
    surface = np.array([0.0, c2[1] + RackParams().inspected.radius, c2[2]])
    dq = np.zeros(m.n)
    ctl = HybridController(m, RoverParams(), RackParams(), params)
    plant = m.arm.createData()
    state = HybridState()
    wrench = np.zeros(6)
    log = {k: [] for k in ('t', 'pos', 'rot', 'f', 'f_des', 'lam', 'pipe', 'self', 'q')}
    h = CONTROL_DT / PLANT_SUBSTEPS
    for k in range(int(round(duration / CONTROL_DT))):
        t = k * CONTROL_DT
        f_des = force_reference(t)
        out = ctl.step(state, q, dq, 0.0, 0.0, path.sample(t), f_des, StabilizationRequest(), wrench)
        state, d = out.state, out.diagnostics
        for key, v in (('t', t), ('pos', d.ee_pos_err), ('rot', d.ee_rot_err), ('f', d.f_meas),
                       ('f_des', f_des), ('lam', d.lam), ('pipe', d.min_obstacle_distance),
                       ('self', d.min_self_distance), ('q', q.copy())):
            log[key].append(v)
        m.arm.gravity.linear = rm.gravity_in_rover_frame(0.0)
        for _ in range(PLANT_SUBSTEPS):
            pin.forwardKinematics(m.arm, plant, q, dq)
            pin.updateFramePlacements(m.arm, plant)
            tip = plant.oMf[m.ee_frame]
            depth = float(normal @ (surface - tip.translation))
            fext = [pin.Force.Zero() for _ in range(m.arm.njoints)]
            F = np.zeros(3)
            if depth > 0.0 and np.linalg.norm((tip.translation - surface)[1:]) < 0.05:
                v = pin.getFrameVelocity(m.arm, plant, m.ee_frame, pin.LOCAL_WORLD_ALIGNED).linear
                F = -max(CONTACT_STIFFNESS * depth + CONTACT_DAMPING * float(normal @ -v), 0.0) * tip.rotation[:, 2]
                fext[m.arm.njoints - 1] = plant.oMi[m.arm.njoints - 1].actInv(
                    pin.Force(F, np.cross(tip.translation, F)))
            a = pin.aba(m.arm, plant, q, dq, out.tau, fext)
            dq = dq + h * a
            q = q + h * dq
        wrench = np.concatenate([tip.rotation.T @ F, np.zeros(3)])
    return {k: np.array(v) for k, v in log.items()}


@pytest.fixture(scope='module')
def closed_loop(robot):
    return simulate(robot)


def test_closed_loop_tracks_the_case2_like_trajectory(closed_loop):
    log = closed_loop
    at = np.searchsorted(log['t'], 5.0)                        # end of the hold before contact
    print(f"\ntracking at t = 5 s: position {log['pos'][at]:.2e} m, orientation {log['rot'][at]:.2e} rad, "
          f"max position error before {np.max(log['pos'][:at]):.2e} m")
    assert log['pos'][at] < 2e-3 and log['rot'][at] < 0.01
    assert np.max(log['pos'][:at]) < 0.01                      # and tracked all the way


def test_closed_loop_force_tracks_the_ramps(closed_loop):
    log = closed_loop
    settled = log['t'] >= 6.5
    err = log['f'][settled] - log['f_des'][settled]
    rmse = np.sqrt(np.mean(err ** 2))
    peaks = []
    for start, end, level in ((6.0, 8.5, 3.0), (9.0, 11.0, 6.0), (11.5, 13.5, 9.0)):
        plateau = (log['t'] >= start) & (log['t'] < end)
        peaks.append(float(np.max(log['f'][plateau])))
        assert peaks[-1] < 1.1 * level
    print(f'\nforce RMSE from 6.5 s: {rmse:.4f} N; plateau peaks {[round(p, 3) for p in peaks]} N')
    assert rmse < 0.2
    assert np.all(log['lam'][log['t'] >= 6.0] == 1.0)


def test_closed_loop_avoidance_keeps_d0_where_the_bare_controller_collides(robot, closed_loop):
    """With eq. (16): every link >= d0 from the pipes on the way (the last links touch the inspected pipe
    by design during the contact) and from each other all along; without it the coil folds into itself."""
    log = closed_loop
    approach = log['t'] < 5.0
    d0 = HybridParams().avoidance.d0
    assert np.min(log['pipe'][approach]) >= d0
    assert np.min(log['self']) >= d0
    base = HybridParams()
    bare = simulate(robot, replace(base, avoidance=replace(base.avoidance, k1_pipe=0.0, k1_self=0.0)), 3.0)
    print(f"\nclearances: link-pipe before contact {np.min(log['pipe'][approach]):.4f} m, overall "
          f"{np.min(log['pipe']):.4f} m; link-link {np.min(log['self']):.4f} m; "
          f"link-link without avoidance {np.min(bare['self']):.4f} m")
    assert np.min(bare['self']) < 0.0


def test_planner_case2_unfold_is_tracked_in_the_world_frame(robot):
    """The planner's Case-2 plan (world frame, rover rolled to theta_0): its 6 s unfold from the rest
    configuration to the first inspection pose, tracked on the perfect-model plant with the rover fixed.
    (The 2 s path through the gap that follows is not tracked: see docs/HYBRID_CONTROL.md.)"""
    from piperack import resources
    from piperack.core.case2 import plan_case2
    m = robot
    plan = plan_case2(resources.config_path('case2_inspection.yaml'), model=m)
    roll = float(pin.rpy.matrixToRpy(plan.rover_pose.rotation)[0])
    desc = plan.config.description
    ctl = HybridController(m, desc.robot.rover, desc.rack)
    assert np.allclose(ctl.pipes_in_rover_frame(roll)[0], plan.rover_pose.actInv(
        np.array([0.0, *desc.rack.support.center])), atol=1e-12)
    q, dq, state = np.array(REST_CONFIGURATION), np.zeros(m.n), HybridState()
    plant = m.arm.createData()
    h = CONTROL_DT / PLANT_SUBSTEPS
    unfold_end = plan.trajectory.start_time + plan.durations[0]
    worst = 0.0
    for k in range(int(round(plan.durations[0] / CONTROL_DT)) + 1):
        t = plan.trajectory.start_time + k * CONTROL_DT
        out = ctl.step(state, q, dq, roll, 0.0, plan.sample(t), 0.0, StabilizationRequest(), np.zeros(6))
        state = out.state
        worst = max(worst, out.diagnostics.ee_pos_err)
        m.arm.gravity.linear = rm.gravity_in_rover_frame(roll)
        for _ in range(PLANT_SUBSTEPS):
            dq = dq + h * pin.aba(m.arm, plant, q, dq, out.tau)
            q = q + h * dq
    T = plan.rover_pose * rm.ee_pose(m, rm.create_data(m), q)
    goal = plan.sample(unfold_end).pose
    assert np.linalg.norm(T.translation - goal.translation) < 2e-3
    assert np.linalg.norm(pin.log3(T.rotation.T @ goal.rotation)) < 0.01
    err_p = np.linalg.norm(T.translation - goal.translation)
    print(f'\nplanner Case-2 unfold: final {err_p:.2e} m, max {worst:.2e} m')
    assert worst < 5e-3 and out.diagnostics.min_obstacle_distance >= HybridParams().avoidance.d0


# --- The step written plainly (one matrix per quantity, no shared or cached work): the reference the
# optimised HybridController.step must reproduce to rounding. ---

def reference_step(ctl, state, q, dq, roll, roll_rate, reference, f_des, request, wrench):
    """Eqs. (11)-(17) as in docs/HYBRID_CONTROL.md, straightforwardly (contact assist off)."""
    p, arm, n = ctl.params, ctl.arm, ctl.robot.n
    data, ee = arm.createData(), ctl.robot.ee_frame
    roll = ctl.filtered_roll(state, roll, roll_rate)
    arm.gravity.linear = rm.gravity_in_rover_frame(roll)
    T_sw = rover_pose(ctl.rover, ctl.rack, roll).inverse()
    pipes = np.array([T_sw.act(np.array([0.0, *c.center])) for c in (ctl.rack.support, ctl.rack.inspected)])
    pin.forwardKinematics(arm, data, q, dq, np.zeros(n))
    pin.computeJointJacobians(arm, data, q)
    pin.updateFramePlacements(arm, data)
    Jdot_dq = pin.getFrameAcceleration(arm, data, ee, pin.LOCAL).vector
    J = pin.getFrameJacobian(arm, data, ee, pin.LOCAL)
    T_b = data.oMf[ee].copy()
    tip = T_b.translation.copy()
    B = pin.crba(arm, data, q)
    B = np.triu(B) + np.triu(B, 1).T
    B_inv = cho_solve(cho_factor(B), np.eye(n))
    h = pin.nonLinearEffects(arm, data, q, dq).copy()
    surface = float(np.linalg.norm(tip[1:] - pipes[1, 1:]) - ctl.pipe_radius[1])
    f_meas = -float(wrench[2])
    contact = p.contact_force_on > 0.0 and (f_meas >= p.contact_force_on
                                            or (state.contact and f_meas > p.contact_force_off))
    lam_step = 1.0 if contact else cosine_step(surface, p.lambda_d_contact, p.lambda_d_free)
    lam = state.lam + p.lambda_filter * (lam_step - state.lam)
    task = damped_task_inverse(J, B_inv, p.singular_threshold, p.max_damping)
    ref = reference
    if ref.frame == 'world':
        rel = ref.in_frame(T_sw, 'rover')
        w_s = np.array([roll_rate, 0.0, 0.0])
        tw = rel.twist.copy()
        tw[:3] -= np.cross(w_s, rel.pose.translation - pipes[0])
        tw[3:] -= w_s
        ref = TrajectorySample(rel.t, rel.pose, tw, rel.acceleration, 'rover')
    V_b = J @ dq
    X = T_b.actInv(ref.pose)
    R_d, v_d, w_d = ref.pose.rotation, ref.twist[:3], ref.twist[3:]
    V_d = np.concatenate([R_d.T @ v_d, R_d.T @ w_d])
    dV_d = np.concatenate([R_d.T @ (ref.acceleration[:3] - np.cross(w_d, v_d)), R_d.T @ ref.acceleration[3:]])
    V_ref = X.action @ V_d
    dV_ref = X.action @ dV_d - pin.Motion(V_b).cross(pin.Motion(V_ref)).vector
    a_task = selection_matrix(lam) @ (dV_ref + p.k_d * (V_ref - V_b) + p.k_p * pin.log6(X).vector)
    ddq = task.pinv @ (a_task - Jdot_dq)
    N1 = null_space_projector(J, task.pinv)
    levels, offset = [J], state.moment_offset
    if ctl.posture is not None:
        q_ref, dq_ref = ctl.posture.sample(reference.t)
    if p.stabilization.enabled:
        am = arm_moment(arm, data, q, dq, pipes[0])
        if ctl.posture is not None:
            offset += p.stabilization.k_r * request.moment * p.period
            request = ctl._relative_to_posture(request, reference.t, am, pipes[0], state.moment_offset)
        ddq = ddq + stabilization_acceleration(am, request, p.stabilization, task.pinv @ (a_task - Jdot_dq), N1,
                                               B_inv).ddq
        levels.append(am.J_sigma[None, :])
    av = avoidance_torques(data, tip, ctl.skeleton, pipes[:, 1:], ctl.pipe_radius, B_inv, ctl.avoidance_params)
    u_av = B_inv @ av.tau
    if np.abs(u_av).max() > p.max_avoidance_acceleration:
        u_av *= p.max_avoidance_acceleration / np.abs(u_av).max()
    if ctl.posture is not None:
        u_av += p.posture_k_p * (q_ref - q) + p.null_damping * (dq_ref - dq)
    else:
        u_av -= p.null_damping * dq
    J_aug = np.vstack(levels)
    N_aug = np.eye(n) - damped_task_inverse(J_aug, B_inv, p.singular_threshold, p.max_damping).pinv @ J_aug
    ddq = ddq + N_aug @ u_av
    e_f = f_des - f_meas
    integral = state.force_integral + (e_f * p.period if lam >= 1.0 else 0.0)
    tau = B @ ddq + h
    if lam > 0.0:
        tau += lam * (J[2] * f_des + (J.T @ task.Lambda[:, 2]) * (p.k_pf * e_f + p.k_if * integral))
    if ctl.posture is not None and p.friction_compensation > 0.0:
        tau += p.friction_compensation * np.tanh(dq_ref / p.friction_velocity)
    saturated = bool(np.any(np.abs(tau) > ctl.limit))
    if lam <= 0.0:
        integral = 0.0
    elif saturated:
        integral = state.force_integral
    return (np.clip(tau, -ctl.limit, ctl.limit), ddq, HybridState(integral, lam, offset, contact, roll, roll_rate),
            saturated, task.condition, av)


def _short_posture(m, q0, ticks=40, period=0.01):
    """A real ArmReference of a short, slow joint-space motion (CoM and E-E from Pinocchio)."""
    data = rm.create_data(m)
    dq = np.tile(np.linspace(-0.2, 0.2, m.n), (ticks + 1, 1))
    dq[-1] = 0.0
    q = q0 + np.vstack([np.zeros(m.n), np.cumsum(dq[:-1] * period, axis=0)])
    com, com_rate, pos, rot = [], [], [], []
    for qk, dqk in zip(q, dq):
        pin.centerOfMass(m.arm, data.arm, qk, dqk)
        com.append(data.arm.com[0].copy())
        com_rate.append(data.arm.vcom[0].copy())
        T = rm.ee_pose(m, data, qk)
        pos.append(T.translation.copy())
        rot.append(T.rotation.copy())
    zeros6 = np.zeros((ticks + 1, 6))
    return ArmReference(0.0, period, q, dq, pin.SE3.Identity(), np.array(pos), np.array(rot), zeros6,
                        np.array(com), np.array(com_rate), np.array(pos), np.array(rot), zeros6, 1e9, 1e9, 0.0,
                        0.05, 0.05, 0.0, 0.0, 0.0, 0.0)


def random_step_args(ctl: HybridController, q0: np.ndarray, rng: np.random.Generator, i: int) -> tuple:
    """The arguments of one HybridController.step from a random state near q0 (every task active)."""
    m = ctl.robot
    q = q0 + rng.normal(scale=0.25, size=m.n)
    dq = rng.uniform(-0.3, 0.3, m.n)
    T = rm.ee_pose(m, rm.create_data(m), q)
    frame = 'world' if i % 2 else 'rover'
    ref = TrajectorySample(0.1 * i, T * pin.exp6(pin.Motion(rng.normal(scale=0.01, size=6))),
                           rng.normal(scale=0.05, size=6), rng.normal(scale=0.2, size=6), frame)
    if frame == 'world':
        ref = ref.in_frame(rover_pose(ctl.rover, ctl.rack, 0.0), 'world')
    state = HybridState(rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(-0.1, 0.1), bool(i % 3 == 0),
                        rng.uniform(-0.1, 0.1) if i % 4 else math.nan, rng.uniform(-0.05, 0.05))
    return (state, q, dq, rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05), ref, rng.uniform(0, 4),
            StabilizationRequest(rng.normal(), (rng.uniform(-1, 1), rng.uniform(-1, 1))),
            np.r_[0.0, 0.0, -rng.uniform(0, 4), 0.0, 0.0, 0.0])


@pytest.mark.parametrize('variant', ['default', 'filters_latch_saturation', 'no_stabilization', 'posture'])
def test_step_equals_the_plain_reference_step(robot, variant):
    """The optimised step (batched avoidance, LAPACK-direct inverses, the E-E inverse reused for J_aug =
    J, N_aug applied as a product, the rover pose computed once) gives the plain step's torques,
    accelerations, state and diagnostics to rounding, over random states with every task active.  The
    plain step is eqs. (11)-(17): the d0 barrier after them is off here (its own reference:
    test_clearance_barrier.py; the step with it: the test below)."""
    m = robot
    params = {'default': HybridParams(),
              'filters_latch_saturation': HybridParams(roll_filter=0.05, lambda_filter=0.3, contact_force_on=1.0,
                                                       contact_force_off=0.5, torque_limit=0.6),
              'no_stabilization': HybridParams(lambda_filter=0.5,
                                               stabilization=replace(HybridParams().stabilization, enabled=False)),
              'posture': HybridParams(lambda_filter=0.5, friction_compensation=0.05)}[variant]
    params = replace(params, barrier=BarrierParams(enabled=False))
    q0 = first_inspection_configuration()
    posture = _short_posture(m, q0) if variant == 'posture' else None
    ctl = HybridController(m, RoverParams(), RackParams(), params, posture=posture)
    plain = HybridController(m, RoverParams(), RackParams(), params, posture=posture)
    rng = np.random.default_rng(21)
    seen = set()
    for i in range(12):
        args = random_step_args(ctl, q0, rng, i)
        out = ctl.step(*args)
        tau, ddq, new_state, saturated, cond, av = reference_step(plain, *args)
        scale = max(1.0, np.abs(tau).max())
        assert np.allclose(out.tau, tau, rtol=0.0, atol=1e-9 * scale)
        assert np.allclose(out.ddq, ddq, rtol=0.0, atol=1e-9 * max(1.0, np.abs(ddq).max()))
        for name in ('force_integral', 'lam', 'moment_offset', 'roll', 'roll_rate'):
            assert getattr(out.state, name) == pytest.approx(getattr(new_state, name), rel=1e-12, abs=1e-15)
        assert out.state.contact == new_state.contact
        d = out.diagnostics
        assert d.saturated == saturated and d.cond_J == pytest.approx(cond, rel=1e-9)
        assert d.min_obstacle_distance == pytest.approx(av.min_pipe_distance, abs=1e-12)
        assert d.min_self_distance == pytest.approx(av.min_self_distance, abs=1e-12)
        seen.update(d.active_tasks)
        seen.add('saturated' if saturated else 'free')
    expected = {'motion', 'avoidance', 'free'} | (set() if variant == 'default' else {'force'})
    expected |= {'no_stabilization': set(), 'posture': {'stabilization', 'posture'}}.get(variant, {'stabilization'})
    if variant == 'filters_latch_saturation':
        expected.add('saturated')
    assert expected <= seen


def test_the_barrier_changes_the_step_only_where_it_binds(robot):
    """With the d0 barrier on (the default), a step whose rows all hold is the barrier-off step bit for bit
    (torques, accelerations, state); a step where it binds says so and commands another q''."""
    m = robot
    q0 = first_inspection_configuration()
    on = HybridController(m, RoverParams(), RackParams(), HybridParams())
    off = HybridController(m, RoverParams(), RackParams(), HybridParams(barrier=BarrierParams(enabled=False)))
    rng = np.random.default_rng(21)
    bound = 0
    for i in range(24):
        args = random_step_args(on, q0, rng, i)
        a, b = on.step(*args), off.step(*args)
        if a.diagnostics.barrier_rows == 0:
            assert np.array_equal(a.tau, b.tau) and np.array_equal(a.ddq, b.ddq) and a.state == b.state
            assert 'barrier' not in a.diagnostics.active_tasks
        else:
            assert a.diagnostics.barrier_rows > 0 and 'barrier' in a.diagnostics.active_tasks
            assert not np.array_equal(a.ddq, b.ddq)
            bound += 1
    assert 0 < bound < 24


def test_contact_assist_realises_the_request_through_the_pressing_force(robot):
    # In contact (latched by the measured force), the MPC's moment M* becomes Delta f = M* / ell on the
    # force reference; off contact, or with the assist off, the force reference is f_des itself.
    m = robot
    q, dq, ref = _step_inputs(m)
    stab = StabilizationParams(contact_assist=True)
    params = HybridParams(contact_force_on=0.5, contact_force_off=0.1, stabilization=stab)
    ctl = HybridController(m, RoverParams(), RackParams(), params)
    wrench = np.zeros(6)
    wrench[2] = -3.0
    request = StabilizationRequest(moment=-0.5)
    out = ctl.step(HybridState(), q, dq, 0.0, 0.0, ref, 6.0, request, wrench)
    T = rm.ee_pose(m, rm.create_data(m), q)
    lever = pressing_lever(T.translation, T.rotation[:, 2], ctl.pipes_in_rover_frame(0.0)[0])
    want = contact_force_change(-0.5, lever, 6.0, stab)
    assert abs(want) > 0.1
    assert out.diagnostics.f_assist == pytest.approx(want, rel=1e-9)
    assert out.diagnostics.f_des == 6.0
    off = HybridController(m, RoverParams(), RackParams(), dataclasses.replace(
        params, stabilization=dataclasses.replace(stab, contact_assist=False)))
    plain = off.step(HybridState(), q, dq, 0.0, 0.0, ref, 6.0, request, wrench)
    assert plain.diagnostics.f_assist == 0.0
    # the force channel is where they differ: the command carries lambda (J_z^T Delta f + ...)
    assert np.linalg.norm(out.tau - plain.tau) > 1e-3
    free = ctl.step(HybridState(), q, dq, 0.0, 0.0, ref, 6.0, request, np.zeros(6))   # no contact
    assert free.diagnostics.f_assist == 0.0
