"""Validation of the PyBullet plant against rigid-body theory (docs/PLANT.md "Validation")."""
from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from piperack.core import model as rm
from piperack.sim.params import NoiseParams, PlantParams
from piperack.sim.plant import THETA_LIMIT, Plant, PlantCommand

QUIET = NoiseParams(theta=0.0)
# Arm joints locked by a Coulomb friction far above their gravity load: the "folded, rigid arm".
RIGID_ARM = 10.0


def zero(n=21, w1=0.0, w2=0.0):
    return PlantCommand(w1, w2, np.zeros(n))


def rolling_inertia(model: rm.RobotModel, plant: Plant) -> tuple[float, float, float, float]:
    """(I_pipe, M, L, theta) at the plant's state from the URDF through Pinocchio's full model.

    The rover rolling without slip by d(phi) about the pipe axis O moves S on a circle about O
    (y' = -(z_S - O_z) phi', z' = (y_S - O_y) phi', roll' = phi') and turns every wheel relative to the
    rover by (R_p / R_w) phi'.  With G = dv/dphi', I_pipe = G' M(q) G (kinetic-energy inertia: body
    inertias about the axis plus the wheels' spin)."""
    full = model.full
    data = full.createData()
    m0 = plant.measure()
    q, _ = plant.full_state()
    y, z, _ = m0.truth.rover_pose
    o = np.asarray(plant.description.rack.support.center)
    ratio = plant.description.rack.support.radius / plant.description.robot.rover.wheel_radius
    G = np.zeros(full.nv)
    G[[0, 1, 2]] = [-(z - o[1]), y - o[0], 1.0]
    for name in rm.WHEEL_JOINTS:
        G[full.idx_vs[full.getJointId(name)]] = ratio
    M = pin.crba(full, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    com = pin.centerOfMass(full, data, q)
    L = float(np.hypot(com[1] - o[0], com[2] - o[1]))
    return float(G @ M @ G), model.total_mass, L, m0.truth.theta


def test_free_fall_matches_rigid_body_rolling(robot_model):
    prm = PlantParams(joint_friction=RIGID_ARM, noise=QUIET, control_period=0.001)
    with Plant(prm, model=robot_model) as plant:
        I_pipe, M, L, theta0 = rolling_inertia(robot_model, plant)
        t, rate = [], []
        for _ in range(30):
            m = plant.step(zero())
            t.append(m.t)
            rate.append(m.truth.theta_dot)
            assert max(abs(w.slip) for w in m.truth.wheels) < 1e-3      # it rolls
        sim = np.polyfit(t[4:], rate[4:], 1)[0]
    exact = M * rm.GRAVITY * L * np.sin(theta0) / I_pipe
    point_mass = rm.GRAVITY * np.sin(theta0) / L                       # model (6)
    print(f'theta0={theta0:.4f} I_pipe={I_pipe:.4f} M L^2={M * L * L:.4f} theta_ddot sim={sim:.4f} '
          f'exact={exact:.4f} model(6)={point_mass:.4f} sim/model(6)={sim / point_mass:.3f}')
    assert sim == pytest.approx(exact, rel=0.05)
    assert abs(sim / point_mass - 1.0) > 0.2          # the point-mass model is not the plant


def test_static_equilibrium_contact_forces_balance_weight(robot_model):
    """Hold theta0 with a PD + gravity feed-forward: the wheel contact forces carry M g exactly
    (normal and friction components, so the friction sign convention is right)."""
    prm = PlantParams(joint_friction=RIGID_ARM, noise=QUIET)
    with Plant(prm, model=robot_model) as plant:
        m = plant.measure()
        th0 = m.truth.theta
        ratio = plant.description.rack.support.radius / plant.description.robot.rover.wheel_radius
        I_pipe, M, L, _ = rolling_inertia(robot_model, plant)
        for _ in range(100):
            tr = m.truth
            u = (-M * rm.GRAVITY * L * np.sin(tr.theta) / (2 * ratio) - 15 * (tr.theta - th0)
                 - 2 * tr.theta_dot)
            m = plant.step(zero(w1=u, w2=u))
        force = m.truth.wheels[0].force + m.truth.wheels[1].force
        friction = [np.sqrt(w.force @ w.force - w.normal_force ** 2) for w in m.truth.wheels]
    assert abs(m.truth.theta - th0) < 1e-3 and abs(m.truth.theta_dot) < 1e-3
    np.testing.assert_allclose(force, [0.0, 0.0, M * rm.GRAVITY], atol=0.01 * M * rm.GRAVITY)
    assert min(friction) > 5.0      # friction carries load, so a wrong friction sign would show


def test_traction_limit_onset(robot_model):
    """Opposite wheel torques ramped at theta = 0 (no net torque on the rover): no slip while
    tau < 0.97 mu N R_w (N measured on that side), and the first side to slip does so within 3 % of its
    limit.  (Once one side slides the rover turns and the other side's load changes: only the first
    onset is a clean measurement.)"""
    prm = PlantParams(joint_friction=RIGID_ARM, noise=QUIET, initial_theta=0.0, wheel_torque_limit=3.0,
                      control_period=0.001)
    onset = None
    with Plant(prm, model=robot_model) as plant:
        rw = plant.description.robot.rover.wheel_radius
        n = 1200
        for k in range(n):
            tau = 0.6 + 1.2 * k / n
            m = plant.step(zero(w1=tau, w2=-tau))
            usage = [tau / (prm.mu * w.normal_force * rw) for w in m.truth.wheels]
            slip = [abs(w.slip) for w in m.truth.wheels]
            if max(slip) > 1e-3:
                onset = usage[int(np.argmax(slip))]
                break
            assert max(usage) < 1.03
        for _ in range(50):
            m = plant.step(zero(w1=tau, w2=-tau))
    print(f'slip onset at tau = {tau:.4f} N m, tau / (mu N R_w) = {onset:.4f}')
    assert onset == pytest.approx(1.0, abs=0.03)
    assert max(abs(w.slip) for w in m.truth.wheels) > 0.01     # measurable slip above the limit


def _hold_arm(robot_model, q0, compensate: bool, seconds=1.0):
    prm = PlantParams(hold_rover=True, joint_friction=0.0, noise=QUIET, initial_arm_configuration=tuple(q0))
    data = rm.create_data(robot_model)
    with Plant(prm, model=robot_model) as plant:
        m = plant.measure()
        q0 = m.arm_position.copy()      # the configuration kept inside the joint limits
        drift = 0.0
        for _ in range(round(seconds / prm.control_period)):
            tau = rm.gravity_torques(robot_model, data, m.arm_position, m.rover_pose[2]) if compensate \
                else np.zeros(robot_model.n)
            m = plant.step(PlantCommand(0.0, 0.0, tau))
            drift = max(drift, float(np.abs(m.arm_position - q0).max()))
    return drift


@pytest.mark.parametrize('tilt', [0.0, np.pi / 2])
def test_gravity_compensation_holds_arm(robot_model, tilt):
    q0 = np.array(rm.REST_CONFIGURATION)
    q0[1] = tilt                      # rest (coil flat) and first inspection configuration (coil upright)
    drift = _hold_arm(robot_model, q0, compensate=True)
    print(f'tilt={tilt:.3f}: drift with Pinocchio g(q) = {drift * 1e3:.4f} mrad')
    assert drift < 1e-3
    assert _hold_arm(robot_model, q0, compensate=False, seconds=0.3) > 1e-2    # the test can fail


def _probe_on_pipe_configuration(robot_model, plant_params) -> np.ndarray:
    """Planar IK (joints 3..20 and the wrist, coil upright towards pipe 2): probe tip on top of pipe 2,
    probing direction straight down.  Iterated with the rover roll that the arm's CoM implies."""
    data = rm.create_data(robot_model)
    q = np.zeros(robot_model.n)
    q[0] = q[1] = np.pi / 2
    act = np.arange(2, robot_model.n)
    for _ in range(3):
        trial = dataclasses.replace(plant_params, initial_arm_configuration=tuple(q))
        with Plant(trial, model=robot_model) as pl:
            y, z, roll = pl.measure().truth.rover_pose
            center, radius = pl.description.rack.inspected.center, pl.description.rack.inspected.radius
        R = rm.rover_rotation(roll)
        target = R.T @ (np.array([0.0, center[0], center[1] + radius + 5e-4]) - np.array([0.0, y, z]))
        down = R.T @ np.array([0.0, 0.0, -1.0])
        for _ in range(300):
            T = rm.ee_pose(robot_model, data, q)
            J = pin.computeFrameJacobian(robot_model.arm, data.arm, q, robot_model.ee_frame,
                                         pin.LOCAL_WORLD_ALIGNED)[[1, 2, 3]][:, act]
            e = np.array([*(target - T.translation)[1:], np.cross(T.rotation[:, 2], down)[0]])
            q[act] = np.clip(q[act] + 0.3 * J.T @ np.linalg.solve(J @ J.T + 1e-3 * np.eye(3), e),
                             0.9 * robot_model.lower[act], 0.9 * robot_model.upper[act])
    assert np.abs(e).max() < 1e-6
    return q


@pytest.mark.parametrize('f_des', [(0.0, 0.0, 5.0), (1.0, -0.5, 6.0)])
def test_probe_static_force_matches_jacobian_transpose(robot_model, f_des):
    """tau = g(q) + J_b^T [f; 0] presses the probe on pipe 2 (f in B, z_B into the pipe; the tangential
    part inside the friction cone arm_mu f_z): the measured wrench of the pipe on the probe is -f within
    5 % of |f| (the second case checks the friction forces and their sign)."""
    f = np.array(f_des)
    prm = PlantParams(hold_rover=True, joint_friction=0.0, noise=QUIET, initial_theta=0.0)
    q = _probe_on_pipe_configuration(robot_model, prm)
    data = rm.create_data(robot_model)
    with Plant(dataclasses.replace(prm, initial_arm_configuration=tuple(q)), model=robot_model) as plant:
        m = plant.measure()
        wrenches = []
        for k in range(60):
            qm = m.arm_position
            tau = (rm.gravity_torques(robot_model, data, qm, m.rover_pose[2])
                   + rm.body_jacobian(robot_model, data, qm).T @ np.concatenate([f, np.zeros(3)]))
            m = plant.step(PlantCommand(0.0, 0.0, tau))
            if k >= 30:
                wrenches.append(m.probe_wrench)
                assert m.probe_contact
                assert {c.link for c in m.truth.arm_contacts} == {'arm_link_21'}
    fields = m.truth_fields()
    assert fields['probe_contact'] == 1.0 and fields['unplanned_contacts'] == 0.0
    assert fields['probe_force_z_N'] < 0.0 and fields['fell'] == 0.0
    assert {'theta', 'wheel_1_normal_N', 'wheel_2_slip_mps', 'tau_w1_applied', 'ee_z'} <= set(fields)
    w = np.mean(wrenches, axis=0)
    print(f'probe wrench in B (mean of 0.3 s): {np.round(w, 4)}')
    assert np.linalg.norm(w[:3] + f) < 0.05 * np.linalg.norm(f)


def test_free_fall_ends_the_episode(robot_model):
    with Plant(PlantParams(noise=QUIET), model=robot_model) as plant:
        m = plant.measure()
        while not m.done and m.t < 2.0:
            m = plant.step(zero())
        assert m.reason == THETA_LIMIT
        assert abs(m.truth.theta) > plant.params.fall.theta_limit
        t_end = m.t
        m = plant.step(zero())
        assert m.reason == THETA_LIMIT and m.t > t_end           # latched, the plant keeps stepping
    assert 0.2 < t_end < 1.0


def test_clipping_is_reported(robot_model):
    with Plant(PlantParams(noise=QUIET, hold_rover=True), model=robot_model) as plant:
        tau = np.zeros(21)
        tau[3], tau[4] = 12.0, -3.0
        m = plant.step(PlantCommand(1.5, -0.5, tau))
    np.testing.assert_array_equal(m.tau_w_applied, [1.0, -0.5])
    np.testing.assert_array_equal(m.wheel_clipped, [True, False])
    np.testing.assert_array_equal(m.wheel_effort, [0.5, 0.5, -0.25, -0.25])
    assert m.arm_effort[3] == 10.0 and m.arm_effort[4] == -3.0
    assert m.arm_clipped.tolist() == [k == 3 for k in range(21)]


def test_deterministic_for_a_seed(robot_model):
    def run(seed):
        prm = PlantParams(noise=NoiseParams(seed=seed, theta=0.01, joint_position=1e-3))
        with Plant(prm, model=robot_model) as plant:
            out = [plant.step(zero(w1=0.5, w2=0.5)) for _ in range(20)]
        return np.array([np.concatenate([m.rover_pose, m.arm_position, [m.truth.theta]]) for m in out])
    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:, :-1], c[:, :-1])
    np.testing.assert_array_equal(a[:, -1], c[:, -1])      # noise never feeds back into the physics


def test_reset_reproduces_the_episode(robot_model):
    with Plant(PlantParams(), model=robot_model) as plant:
        first = [plant.step(zero(w1=0.3, w2=0.2)).truth.theta for _ in range(10)]
        plant.reset()
        second = [plant.step(zero(w1=0.3, w2=0.2)).truth.theta for _ in range(10)]
    with Plant(PlantParams(), model=robot_model) as plant:
        fresh = [plant.step(zero(w1=0.3, w2=0.2)).truth.theta for _ in range(10)]
    assert first == second == fresh


def test_theta_noise_is_on_the_measured_roll(robot_model):
    prm = PlantParams(noise=NoiseParams(theta=0.01), hold_rover=True, control_period=0.001)
    with Plant(prm, model=robot_model) as plant:
        ms = [plant.step(zero()) for _ in range(400)]
    err = np.array([m.rover_pose - m.truth.rover_pose for m in ms])
    assert err[:, 2].std() == pytest.approx(0.01, rel=0.15)
    assert not err[:, :2].any()                      # only the roll channel has noise configured


def test_initial_pose_stands_on_the_support_pipe(robot_model):
    prm = PlantParams(noise=QUIET)
    with Plant(prm, model=robot_model) as plant:
        m0 = plant.measure()
        m = plant.step(zero())
    # 1e-4: the rover starts 10 um into its resting contact penetration, which turns the CoM slightly
    assert m0.truth.theta == pytest.approx(prm.initial_theta, abs=1e-4)
    assert all(w.in_contact for w in m.truth.wheels)
    assert sum(w.normal_force for w in m.truth.wheels) > 0.5 * robot_model.total_mass * rm.GRAVITY
    assert not m.truth.body_contacts and not m.truth.arm_contacts and not m.done


def test_initial_rate_rolls_without_slip(robot_model):
    prm = PlantParams(noise=QUIET, initial_theta=-0.1, initial_theta_dot=0.4)
    with Plant(prm, model=robot_model) as plant:
        m0 = plant.measure()
        m = plant.step(zero())
    assert m0.truth.theta_dot == pytest.approx(0.4, abs=1e-3)
    assert all(w.in_contact and abs(w.slip) < 1e-4 for w in m.truth.wheels)
    assert m.truth.theta > m0.truth.theta   # moving towards the top as started
