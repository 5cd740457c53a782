"""The d0 barrier (piperack.core.clearance_barrier) against numerical derivatives and a plain solver."""
import dataclasses
import itertools

import numpy as np
import pinocchio as pin
import pytest

from piperack.core import model as rm
from piperack.core.arm_params import MONOTONE_BARRIER_STEP, BarrierParams, HybridParams
from piperack.core.avoidance import AvoidanceParams, build_skeleton, pipe_rows_below, skeleton_geometry
from piperack.core.clearance_barrier import PENALTY, BarrierRows, barrier_filter, barrier_rows
from piperack.core.config import ConfigError, build

RADIUS = np.array([0.1368, 0.1368])
# A slow barrier (lam = 20 1/s): its rows bind on the gentle pushes into the pipe of the projection tests.
GENTLE = BarrierParams(rate=20.0)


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


def geometry(m, data, q, pipes):
    pin.computeJointJacobians(m.arm, data, q)
    pin.updateFramePlacements(m.arm, data)
    return skeleton_geometry(data, data.oMf[m.ee_frame].translation.copy(), build_skeleton(m.arm, AvoidanceParams()),
                             pipes, RADIUS)


def evaluate(m, data, q, pipes, watch=BarrierParams().watch_distance):
    """The link-pipe rows below ``watch`` [m] at q, as the arm controller forms them."""
    return pipe_rows_below(data, geometry(m, data, q, pipes), build_skeleton(m.arm, AvoidanceParams()), watch)


def test_params_are_validated():
    for bad in ({'margin': 0.0}, {'rate': -1.0}, {'watch_distance': 0.0}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            build(BarrierParams, bad, 'barrier')


def held_barrier_path(step: float, h0: float, v0: float, steps: int = 60, period: float = 0.01) -> np.ndarray:
    """h = d - d_safe [m] per period from h0 [m], h0' = v0 [m/s], the acceleration held over each period at
    the barrier's bound d'' = -2 lam d' - lam^2 h (the least the barrier allows), lam = step / period."""
    rate, h, v, path = step / period, h0, v0, []
    for _ in range(steps):
        a = -2.0 * rate * v - rate * rate * h
        h, v = h + v * period + 0.5 * a * period ** 2, v + a * period
        path.append(h)
    return np.array(path)


def held_barrier_matrix(step: float, period: float = 0.01) -> np.ndarray:
    """The recursion of held_barrier_path: (h, h')_{k+1} = A (h, h')_k (clearance_barrier, "In discrete time")."""
    x = step
    return np.array([[1.0 - x * x / 2.0, period * (1.0 - x)], [-x * x / period, 1.0 - 2.0 * x]])


@pytest.mark.parametrize('step', [0.1, 0.3, 0.5, 0.58, 0.6, 0.8, 0.95, 1.05, 1.2])
def test_the_held_barrier_alternates_only_beyond_2_minus_sqrt2_and_diverges_beyond_1(step):
    """lam Ts <= 2 - sqrt(2): both eigenvalues of the held barrier's recursion real and in [0, 1), so no path
    crosses d_safe more than once; beyond it one is negative and the path from its eigenvector alternates
    about d_safe every period; from lam Ts = 1 on that one is below -1 and the path diverges."""
    eig, vec = np.linalg.eig(held_barrier_matrix(step))
    assert np.all(np.isreal(eig))
    assert (eig.real.min() < 0.0) == (step > MONOTONE_BARRIER_STEP)
    if step <= MONOTONE_BARRIER_STEP:
        for h0, v0 in itertools.product((-2e-3, 0.0, 1e-3, 4e-3), (-0.2, -0.05, 0.0, 0.1)):
            h = held_barrier_path(step, h0, v0)
            h = h[np.abs(h) > 1e-12]
            assert np.count_nonzero(np.sign(h[1:]) != np.sign(h[:-1])) <= 1
    else:
        k = int(np.argmin(eig.real))
        h0, v0 = 1e-3 * vec[:, k].real / abs(vec[0, k].real)
        h = held_barrier_path(step, h0, v0, steps=8)
        assert np.all(np.sign(h[1:]) != np.sign(h[:-1]))
        assert (abs(h[-1]) > abs(h0)) == (step > 1.0)


def test_the_default_rate_is_within_the_bound_and_a_rate_beyond_it_is_refused():
    p = HybridParams()
    assert p.barrier.enabled and p.barrier.rate * p.period <= MONOTONE_BARRIER_STEP
    with pytest.raises(ConfigError, match='barrier.rate: at most 58.6'):
        build(HybridParams, {'barrier': {'rate': 60.0}}, 'arm_controller')


def test_rows_rate_is_the_clearances_time_derivative_with_the_pipes_moving(arm):
    """d_i' of each row equals the finite difference of its clearance along (q', the pipes' velocity)."""
    m, data, q, pipes, _ = arm
    rng = np.random.default_rng(3)
    dq, pipe_velocity = rng.normal(size=m.n) * 0.2, rng.normal(size=(2, 2)) * 0.05
    params = BarrierParams(watch_distance=0.08)
    rows = barrier_rows(evaluate(m, data, q, pipes, params.watch_distance), dq, pipe_velocity, 0.031, params)
    pipe_rows = geometry(m, data, q, pipes).clearance[:2 * len(build_skeleton(m.arm, AvoidanceParams()).seg_joint)]
    near = np.flatnonzero(pipe_rows < params.watch_distance)
    assert len(rows.distance) == len(near) >= 2 and np.array_equal(rows.distance, pipe_rows[near])
    dt = 1e-6
    ahead = geometry(m, data, q + dt * dq, pipes + dt * pipe_velocity).clearance[near]
    behind = geometry(m, data, q - dt * dq, pipes - dt * pipe_velocity).clearance[near]
    assert np.allclose(rows.rate, (ahead - behind) / (2 * dt), atol=1e-7)
    lam = params.rate
    assert np.allclose(rows.rhs, -2 * lam * rows.rate - lam ** 2 * (rows.distance - 0.031))


def test_a_nominal_that_meets_every_row_is_returned_itself(arm):
    m, data, q, pipes, B = arm
    rows = barrier_rows(evaluate(m, data, q, pipes), np.zeros(m.n), np.zeros((2, 2)), 0.031, GENTLE)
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
    rows = barrier_rows(evaluate(m, data, q, pipes, 0.08), np.zeros(m.n), np.zeros((2, 2)), 0.031,
                        dataclasses.replace(GENTLE, watch_distance=0.08))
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
    near = evaluate(m, data, q, pipes)
    J = pin.getFrameJacobian(m.arm, data, m.ee_frame, pin.LOCAL)
    B_inv = np.linalg.inv(B)
    Lambda = np.linalg.inv(J @ B_inv @ J.T)
    metric = B_inv - (B_inv @ J.T @ Lambda) @ (J @ B_inv)
    rows = barrier_rows(near, np.zeros(m.n), np.zeros((2, 2)), 0.031, GENTLE)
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
