"""The d0 barrier (piperack.core.clearance_barrier) against numerical derivatives and a plain solver."""
import itertools

import numpy as np
import pinocchio as pin
import pytest

from piperack.core import model as rm
from piperack.core.arm_params import BarrierParams
from piperack.core.avoidance import AvoidanceParams, build_skeleton, clearances
from piperack.core.clearance_barrier import PENALTY, BarrierRows, barrier_filter, barrier_rows
from piperack.core.config import ConfigError, build

RADIUS = np.array([0.1368, 0.1368])


@pytest.fixture(scope='module')
def arm():
    """A chain curled in the y-z plane, the inspected pipe beside it 0.035 m from its middle link: four
    links in the barrier's watch, none inside a pipe."""
    m = rm.load_robot_model()
    data = m.arm.createData()
    q = np.zeros(m.n)
    q[1] = np.pi / 2
    q[2:20] = -0.15
    pin.forwardKinematics(m.arm, data, q)
    mid = data.oMi[10].translation[1:]
    pipes = np.array([[0.0, -0.2611], mid + np.array([-(0.1368 + AvoidanceParams().link_radius + 0.035), 0.0])])
    B = pin.crba(m.arm, data, q)
    B = np.triu(B) + np.triu(B, 1).T
    return m, data, q, pipes, B


def evaluate(m, data, q, pipes):
    pin.computeJointJacobians(m.arm, data, q)
    pin.updateFramePlacements(m.arm, data)
    return clearances(data, data.oMf[m.ee_frame].translation.copy(), build_skeleton(m.arm, AvoidanceParams()),
                      pipes, RADIUS)


def test_params_are_validated():
    for bad in ({'margin': 0.0}, {'rate': -1.0}, {'watch_distance': 0.0}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            build(BarrierParams, bad, 'barrier')


def test_rows_rate_is_the_clearances_time_derivative_with_the_pipes_moving(arm):
    """d_i' of each row equals the finite difference of its clearance along (q', the pipes' velocity)."""
    m, data, q, pipes, _ = arm
    rng = np.random.default_rng(3)
    dq, pipe_velocity = rng.normal(size=m.n) * 0.2, rng.normal(size=(2, 2)) * 0.05
    params = BarrierParams(watch_distance=0.08)
    cl = evaluate(m, data, q, pipes)
    rows = barrier_rows(cl, dq, pipe_velocity, 0.031, params)
    near = cl.pipe_distance < params.watch_distance
    assert len(rows.distance) == np.count_nonzero(near) >= 2
    dt = 1e-6
    ahead = evaluate(m, data, q + dt * dq, pipes + dt * pipe_velocity).pipe_distance[near]
    behind = evaluate(m, data, q - dt * dq, pipes - dt * pipe_velocity).pipe_distance[near]
    assert np.allclose(rows.rate, (ahead - behind) / (2 * dt), atol=1e-7)
    lam = params.rate
    assert np.allclose(rows.rhs, -2 * lam * rows.rate - lam ** 2 * (rows.distance - 0.031))


def test_a_nominal_that_meets_every_row_is_returned_itself(arm):
    m, data, q, pipes, B = arm
    rows = barrier_rows(evaluate(m, data, q, pipes), np.zeros(m.n), np.zeros((2, 2)), 0.031, BarrierParams())
    ddq = np.linalg.solve(B, rows.gradient.sum(axis=0))     # pushes every near link away
    out, binding = barrier_filter(ddq, np.linalg.inv(B), rows)
    assert out is ddq and binding == 0


def reference_projection(ddq, B, G, r):
    """min (x' B x)/2 + rho/2 |s|^2 s.t. G x + s >= r, by enumerating the active sets (plain KKT)."""
    best = None
    B_inv = np.linalg.inv(B)
    for k in range(len(r) + 1):
        for active in itertools.combinations(range(len(r)), k):
            a = list(active)
            mu = np.zeros(len(r))
            if a:
                M = G[a] @ B_inv @ G[a].T + np.eye(len(a)) / PENALTY
                mu[a] = np.linalg.solve(M, r[a])
            x = B_inv @ G.T @ mu
            slack = mu / PENALTY
            if np.all(mu >= -1e-12) and np.all(G @ x + slack >= r - 1e-9):
                cost = 0.5 * x @ B @ x + 0.5 * PENALTY * slack @ slack
                if best is None or cost < best[0]:
                    best = (cost, ddq + x)
    return best[1]


def test_a_violating_nominal_is_projected_in_the_inertia_metric(arm):
    """The filtered q'' equals the plain KKT solution of the projection and meets every row up to the
    soft rows' penalty (1e-3 of the deficit here)."""
    m, data, q, pipes, B = arm
    cl = evaluate(m, data, q, pipes)
    rows = barrier_rows(cl, np.zeros(m.n), np.zeros((2, 2)), 0.031, BarrierParams(watch_distance=0.08))
    ddq = -np.linalg.solve(B, rows.gradient.sum(axis=0)) * 5.0   # drives the links into the pipes
    out, binding = barrier_filter(ddq, np.linalg.inv(B), rows)
    before = rows.rhs - rows.gradient @ ddq
    assert binding >= 1 and before.min() > 50.0
    assert np.all(rows.rhs - rows.gradient @ out <= 1e-3 * before.max())
    expect = reference_projection(ddq, B, rows.gradient, rows.rhs - rows.gradient @ ddq)
    assert np.allclose(out, expect, atol=1e-6 * np.abs(expect).max())


def test_contradicting_rows_give_the_least_squares_compromise():
    """Two rows asking for opposite accelerations of one coordinate: no answer exists, the soft rows
    meet half way (the penalty balances both deficits)."""
    B_inv = np.eye(2)
    rows = BarrierRows(np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([1.0, 1.0]), np.zeros(2), np.zeros(2))
    out, binding = barrier_filter(np.zeros(2), B_inv, rows)
    assert binding == 2 and np.allclose(out, 0.0, atol=1e-6)


def test_in_a_tasks_null_space_metric_the_task_acceleration_is_kept(arm):
    """With B^-1 restricted to the null space of the E-E task (the metric while pressing), the change
    leaves J q'' as it was and meets the rows the null space can move (here the two middle links' rows
    cannot move: the chain is planar), moving the arm's body only."""
    m, data, q, pipes, B = arm
    cl = evaluate(m, data, q, pipes)
    J = pin.getFrameJacobian(m.arm, data, m.ee_frame, pin.LOCAL)
    B_inv = np.linalg.inv(B)
    Lambda = np.linalg.inv(J @ B_inv @ J.T)
    metric = B_inv - (B_inv @ J.T @ Lambda) @ (J @ B_inv)
    rows = barrier_rows(cl, np.zeros(m.n), np.zeros((2, 2)), 0.031, BarrierParams())
    ddq = -np.linalg.solve(B, rows.gradient.sum(axis=0))
    out, binding = barrier_filter(ddq, metric, rows)
    assert binding >= 1
    assert np.allclose(J @ out, J @ ddq, atol=1e-9 * np.abs(out).max())
    movable = np.einsum('ij,jk,ik->i', rows.gradient, metric, rows.gradient) > 1e-6
    before, after = rows.rhs - rows.gradient @ ddq, rows.rhs - rows.gradient @ out
    assert movable.sum() >= 2 and np.all(after[movable] <= 0.05 * before[movable])


def test_a_qp_without_a_finite_answer_leaves_the_nominal_and_says_so():
    """An unbounded demand (an infinite bound) has no finite answer: q'' stays the nominal, flagged -1."""
    rows = BarrierRows(np.array([[1.0, 0.0]]), np.array([np.inf]), np.zeros(1), np.zeros(1))
    ddq = np.array([0.5, -0.5])
    out, binding = barrier_filter(ddq, np.eye(2), rows)
    assert out is ddq and binding == -1
