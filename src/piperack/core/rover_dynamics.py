"""Rover-on-pipe dynamics and support constraints of Section 6: model (6), constraints (7) and (8).

State x = [theta, theta_dot] (rad, rad/s), theta the whole-robot CoM angle about the support-pipe axis,
positive about +x (C_0 - O = L (-sin theta, cos theta)).  Input u = [u1, tau_w1, tau_w2]: u1 = signed
magnitude of the arm force F_p [N] acting at C_0 along t_0 = (-cos theta, -sin theta) (so its moment
about the pipe axis is +L u1), tau_w1 / tau_w2 the equivalent-wheel torques [N m] of wheel 1 (+y side
of S, "dx") and wheel 2 (-y side, "sx"); a positive wheel torque gives a positive generalised torque on
theta.  Geometry (L, L_1, theta_s, gamma_s) comes every step from
:class:`piperack.core.geometry.RoverPipeGeometry`.

Both dynamics forms are  theta_ddot = alpha sin(theta) + beta . u  (continuous time) with

* ``point_mass`` (the paper's eq. 6): alpha = g / L, beta = (1/(m L), cos(theta_s,dx)/(m L R_w),
  cos(theta_s,sx)/(m L R_w));
* ``urdf`` (physically derived): I(L) theta_ddot = m g L sin(theta) + L u1 + (R_p/R_w)(tau_w1 + tau_w2),
  with I(L) = I_c + m L^2 the inertia about the pipe axis including the wheels' spin through the rolling
  constraint (I_c from the URDF through Pinocchio, :func:`pipe_axis_inertia`).

Eq. (6) in discrete time is explicit Euler with the sample time Ts:
  f(x, u) = [x1 + Ts x2,  x2 + Ts (alpha sin x1 + beta . u)].

Constraints (7) and (8) are, with the force vectors F_w1, F_w2 at the contacts of wheels dx and sx
(docs/MPC.md derives them):
  F_n(theta, u) = F_s . n_0 = m g cos(theta) + n_u . u,     F_t(theta, u) = F_s . t_0 = m g sin(theta) + t_u . u,
  F_n1 = F_n > 0,   F_n2 = |F_t| - tan(gamma_s) F_n < 0,
  F_n3 = |tau_w1| - k_1 cos(theta) < 0,   F_n4 = |tau_w2| - k_2 cos(theta) < 0,
  k_1 = mu m g R_w L_1,sx / D,  k_2 = mu m g R_w L_1,dx / D,  D = L_1,sx cos(theta_s,dx) + L_1,dx cos(theta_s,sx).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from piperack.core import geometry
from piperack.core import model as rm
from piperack.core.geometry import RoverPipeGeometry
from piperack.core.model import GRAVITY, ROVER_JOINTS, WHEEL_JOINTS, RobotModel
from piperack.core.params import PipeParams, RoverParams

ModelForm = Literal['urdf', 'point_mass']


@dataclass(frozen=True)
class RoverModel:
    """Parameters of the rover-on-pipe model (SI units).

    ``inertia_com`` is I_c = I_pipe - m L_ref^2: the whole robot's inertia about the axis through C_0
    parallel to the pipe plus the wheels' spin (used by the ``urdf`` form only).
    """

    form: ModelForm
    mass: float
    inertia_com: float
    wheel_radius: float
    pipe_radius: float
    g: float = GRAVITY

    def inertia(self, L: float) -> float:
        """Rotational inertia about the pipe axis [kg m^2] for the CoM at distance L from it."""
        point = self.mass * L * L
        return point if self.form == 'point_mass' else self.inertia_com + point

    def with_form(self, form: ModelForm, mass_scale: float = 1.0) -> 'RoverModel':
        """The same robot in ``form``, every mass (hence every inertia) multiplied by ``mass_scale``."""
        return dataclasses.replace(self, form=form, mass=self.mass * mass_scale,
                                   inertia_com=self.inertia_com * mass_scale)


@dataclass(frozen=True)
class ConstraintCoefficients:
    """Coefficients of (7), (8) for one geometry.

    F_n = mg cos(theta) + n_u.u, F_t = mg sin(theta) + t_u.u, tau_bound_j = k_j cos(theta).
    """

    mg: float
    n_u: tuple[float, float, float]
    t_u: tuple[float, float, float]
    tan_gamma: float
    k1: float
    k2: float


@dataclass(frozen=True)
class SupportConstraints:
    """Values of (7), (8) at one (x, u): F_n1 > 0 and F_n2, F_n3, F_n4 < 0 hold; bounds in N m."""

    F_n1: float
    F_n2: float
    F_n3: float
    F_n4: float
    tau_bound_1: float
    tau_bound_2: float


def dynamics_coefficients(model: RoverModel, geo: RoverPipeGeometry) -> tuple[float, tuple[float, float, float]]:
    """(alpha [1/s^2], beta [1/(s^2 N), 1/(s^2 N m), 1/(s^2 N m)]) of theta_ddot = alpha sin(theta) + beta.u."""
    L, m, rw = geo.L, model.mass, model.wheel_radius
    if model.form == 'point_mass':
        mL = m * L
        return model.g / L, (1.0 / mL, math.cos(geo.theta_s_dx) / (mL * rw), math.cos(geo.theta_s_sx) / (mL * rw))
    inertia = model.inertia(L)
    b = model.pipe_radius / (rw * inertia)
    return m * model.g * L / inertia, (L / inertia, b, b)


def acceleration(model: RoverModel, geo: RoverPipeGeometry, theta: float, u: np.ndarray) -> float:
    """Continuous-time theta_ddot [rad/s^2]."""
    alpha, beta = dynamics_coefficients(model, geo)
    return alpha * math.sin(theta) + beta[0] * u[0] + beta[1] * u[1] + beta[2] * u[2]


def discrete_step(model: RoverModel, geo: RoverPipeGeometry, x: np.ndarray, u: np.ndarray, Ts: float) -> np.ndarray:
    """f(x, u) of eq. (6): explicit Euler over Ts [s]."""
    return np.array([x[0] + Ts * x[1], x[1] + Ts * acceleration(model, geo, x[0], u)])


def jacobians(model: RoverModel, geo: RoverPipeGeometry, x: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """(df/dx 2x2, df/du 2x3) of eq. (6) at x (f is affine in u, so neither depends on u)."""
    alpha, beta = dynamics_coefficients(model, geo)
    A = np.array([[1.0, Ts], [Ts * alpha * math.cos(x[0]), 1.0]])
    B = np.array([[0.0, 0.0, 0.0], [Ts * beta[0], Ts * beta[1], Ts * beta[2]]])
    return A, B


def plant_step(model: RoverModel, geo: RoverPipeGeometry, x: np.ndarray, u: np.ndarray, Ts: float,
               substeps: int = 10, moment: float = 0.0) -> np.ndarray:
    """The continuous-time model integrated over Ts with u held (RK4, ``substeps`` steps): the plant.

    ``moment``: an external moment about the pipe axis [N m], positive about +x, held over Ts; it adds
    moment / I to theta_ddot, I = L / beta_0 the model's inertia about the axis (both forms).
    """
    alpha, beta = dynamics_coefficients(model, geo)
    drive = beta[0] * u[0] + beta[1] * u[1] + beta[2] * u[2] + moment * beta[0] / geo.L
    h = Ts / substeps
    th, om = float(x[0]), float(x[1])
    for _ in range(substeps):
        k1t, k1o = om, alpha * math.sin(th) + drive
        k2t, k2o = om + 0.5 * h * k1o, alpha * math.sin(th + 0.5 * h * k1t) + drive
        k3t, k3o = om + 0.5 * h * k2o, alpha * math.sin(th + 0.5 * h * k2t) + drive
        k4t, k4o = om + h * k3o, alpha * math.sin(th + h * k3t) + drive
        th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t)
        om += h / 6.0 * (k1o + 2.0 * k2o + 2.0 * k3o + k4o)
    return np.array([th, om])


def constraint_coefficients(model: RoverModel, geo: RoverPipeGeometry, mu: float) -> ConstraintCoefficients:
    """Coefficients of (7) and (8) for the geometry ``geo`` and friction coefficient ``mu``.

    F_w1 = (tau_w1/R_w)(-cos(theta - theta_s,dx), -sin(theta - theta_s,dx)) (wheel 1 = dx, its contact at
    angle theta - theta_s,dx) and F_w2 = (tau_w2/R_w)(-cos(theta + theta_s,sx), -sin(theta + theta_s,sx)),
    both tangent to the pipe at their contact; projected on n_0 = (sin, -cos) and t_0 = (-cos, -sin).
    """
    rw, mg = model.wheel_radius, model.mass * model.g
    den = geo.L1_sx * math.cos(geo.theta_s_dx) + geo.L1_dx * math.cos(geo.theta_s_sx)
    k = mu * mg * rw / den
    return ConstraintCoefficients(
        mg=mg,
        n_u=(0.0, -math.sin(geo.theta_s_dx) / rw, math.sin(geo.theta_s_sx) / rw),
        t_u=(1.0, math.cos(geo.theta_s_dx) / rw, math.cos(geo.theta_s_sx) / rw),
        tan_gamma=math.tan(geo.gamma_s), k1=k * geo.L1_sx, k2=k * geo.L1_dx)


def evaluate_constraints(c: ConstraintCoefficients, theta: float, u: np.ndarray) -> SupportConstraints:
    """F_n1..F_n4 of (7), (8) (paper Sec. 8.1 form) for precomputed coefficients."""
    ct, st = math.cos(theta), math.sin(theta)
    fn = c.mg * ct + c.n_u[1] * u[1] + c.n_u[2] * u[2]
    ft = c.mg * st + c.t_u[0] * u[0] + c.t_u[1] * u[1] + c.t_u[2] * u[2]
    b1, b2 = c.k1 * ct, c.k2 * ct
    return SupportConstraints(F_n1=fn, F_n2=abs(ft) - c.tan_gamma * fn, F_n3=abs(u[1]) - b1,
                              F_n4=abs(u[2]) - b2, tau_bound_1=b1, tau_bound_2=b2)


def support_constraints(model: RoverModel, geo: RoverPipeGeometry, x: np.ndarray, u: np.ndarray,
                        mu: float) -> SupportConstraints:
    """F_n1..F_n4 of (7), (8) at state x, input u, geometry ``geo`` (also for judging a plant's truth)."""
    return evaluate_constraints(constraint_coefficients(model, geo, mu), float(x[0]), u)


def standing_geometry(rover: RoverParams, pipe: PipeParams, com_in_s: np.ndarray, theta: float
                      ) -> RoverPipeGeometry:
    """Geometry of the rover standing on ``pipe`` (every wheel touching) with its CoM at angle theta."""
    roll = geometry.roll_for_theta(rover, pipe, com_in_s, theta)
    return geometry.rover_pipe_geometry(rover, pipe, geometry.standing_pose(rover, pipe, roll), roll, com_in_s)


def rolling_configuration(robot: RobotModel, rover: RoverParams, pipe: PipeParams, q_arm: np.ndarray,
                          roll: float) -> tuple[np.ndarray, np.ndarray]:
    """The full model's configuration standing on ``pipe``, and the Jacobian G of rolling on it.

    The rover rolled by ``roll`` and the arm at ``q_arm``, and G = dq/dphi of rolling (no slip): S's
    origin turns about the pipe centre, the roll joint turns by phi, each wheel turns relative to the
    rover by (R_p/R_w) phi.
    """
    full = robot.full
    origin = geometry.standing_pose(rover, pipe, roll)
    q = pin.neutral(full)
    G = np.zeros(full.nv)
    h = geometry.standing_height(rover, pipe)
    values = {'rover_y': origin[0], 'rover_z': origin[1], 'rover_roll': roll}
    rates = {'rover_y': -h * math.cos(roll), 'rover_z': -h * math.sin(roll), 'rover_roll': 1.0}
    for name in ROVER_JOINTS:
        j = full.joints[full.getJointId(name)]
        q[j.idx_q] = values[name]
        G[j.idx_v] = rates[name]
    for name in WHEEL_JOINTS:
        G[full.joints[full.getJointId(name)].idx_v] = pipe.radius / rover.wheel_radius
    for i, name in enumerate(robot.joint_names):
        q[full.joints[full.getJointId(name)].idx_q] = q_arm[i]
    return q, G


def pipe_axis_inertia(robot: RobotModel, rover: RoverParams, pipe: PipeParams, q_arm: np.ndarray,
                      theta: float = 0.0) -> float:
    """I_pipe [kg m^2]: kinetic-energy inertia of the whole robot rolling on ``pipe`` (no slip).

    With the arm held at ``q_arm`` and the rover standing, one coordinate phi (the roll) moves everything
    (:func:`rolling_configuration`): with G = dq/dphi, I_pipe = G' M(q) G, M the joint-space inertia of
    ``robot.full``: rigid-body inertia about the pipe axis plus the wheels' spin.
    """
    roll = geometry.roll_for_theta(rover, pipe, _robot_com(robot, q_arm), theta)
    q, G = rolling_configuration(robot, rover, pipe, q_arm, roll)
    M = pin.crba(robot.full, robot.full.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    return float(G @ M @ G)


def _robot_com(robot: RobotModel, q_arm: np.ndarray) -> np.ndarray:
    return rm.robot_com(robot, rm.create_data(robot), np.asarray(q_arm, dtype=float))


def rover_model_from_urdf(robot: RobotModel, rover: RoverParams, pipe: PipeParams, q_arm: np.ndarray,
                          form: ModelForm = 'urdf') -> RoverModel:
    """The rover model of the URDF robot with the arm at ``q_arm``: m, I_c, R_w, R_p."""
    com = _robot_com(robot, q_arm)
    geo = standing_geometry(rover, pipe, com, 0.0)
    m = robot.total_mass
    inertia = pipe_axis_inertia(robot, rover, pipe, q_arm)
    return RoverModel(form=form, mass=m, inertia_com=inertia - m * geo.L ** 2,
                      wheel_radius=rover.wheel_radius, pipe_radius=pipe.radius)
