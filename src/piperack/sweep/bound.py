"""The region of attraction the wheels' torque box allows: the bound beside the Case 1 map.

With the arm folded and at rest the MPC's model is I(L) theta'' = m g L sin(theta) + (R_p/R_w)(tau_w1 +
tau_w2), |tau_wj| <= tau_max (eq. 9).  The largest restoring moment is M = 2 (R_p/R_w) tau_max; it holds
the rover statically up to theta* = asin(M / (m g L)).  A state is recoverable when braking with M
stops the rover before theta* (the stable manifold of the saddle at theta*):

    1/2 I theta'^2 <= M (theta* - |theta|) - m g L (cos|theta| - cos theta*)  for theta' moving outwards,

and any inward-moving state inside theta* is recoverable.  The slip constraint (8) and the |theta| <=
20 deg state bound of eq. (9) can only shrink this set: it is an upper bound of what any controller with
these wheels recovers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from piperack import resources
from piperack.core import model as rm
from piperack.core import rover_dynamics as rd
from piperack.core.params import load_description

STATE_BOUND_RAD = math.radians(20.0)   # |theta| bound of the MPC (eq. 9)


@dataclass(frozen=True)
class TorqueBound:
    """The recoverable set of the folded robot for one wheel torque limit [N m]."""

    wheel_torque_limit: float
    hold_angle_rad: float      # theta*: beyond it the wheels cannot hold the rover statically
    inertia: float             # I(L) about the pipe axis [kg m^2]
    gravity_moment: float      # m g L [N m]

    @property
    def moment(self) -> float:
        """Largest restoring moment of the wheels [N m]."""
        return self.gravity_moment * math.sin(self.hold_angle_rad)

    def max_outward_rate(self, theta: np.ndarray) -> np.ndarray:
        """Largest |theta'| [rad/s] moving away from 0 from which the rover is recovered (NaN beyond
        theta*, where no outward motion is recoverable)."""
        a = np.abs(np.asarray(theta, dtype=float))
        star = self.hold_angle_rad
        energy = self.moment * (star - a) - self.gravity_moment * (np.cos(a) - math.cos(star))
        return np.where(a <= star, np.sqrt(np.maximum(2.0 * energy / self.inertia, 0.0)), np.nan)

    def min_inward_rate(self, theta: np.ndarray) -> np.ndarray:
        """Smallest |theta'| [rad/s] moving towards 0 that recovers the rover from beyond theta*
        (0 inside theta*)."""
        a = np.abs(np.asarray(theta, dtype=float))
        star = self.hold_angle_rad
        energy = self.gravity_moment * (np.cos(star) - np.cos(a)) - self.moment * (a - star)
        return np.where(a > star, np.sqrt(np.maximum(2.0 * energy / self.inertia, 0.0)), 0.0)

    def recoverable(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        """True where (theta [rad], theta' [rad/s]) lies inside the bound."""
        theta, theta_dot = np.broadcast_arrays(np.asarray(theta, float), np.asarray(theta_dot, float))
        outward = theta * theta_dot > 0.0
        rate = np.abs(theta_dot)
        inside = np.abs(theta) <= self.hold_angle_rad
        ok_out = inside & (rate <= np.nan_to_num(self.max_outward_rate(theta), nan=-1.0))
        ok_in = rate >= self.min_inward_rate(theta)
        return np.where(outward, ok_out, ok_in)


@lru_cache(maxsize=None)
def _folded_model() -> tuple[float, float, float]:
    """(m g L [N m], I(L) [kg m^2], R_p / R_w) of the robot folded in its rest configuration."""
    desc = load_description(resources.config_path('robot.yaml'))
    robot = rm.load_robot_model()
    rover, pipe = desc.robot.rover, desc.rack.support
    q = np.asarray(rm.REST_CONFIGURATION, dtype=float)
    model = rd.rover_model_from_urdf(robot, rover, pipe, q)
    com = rm.robot_com(robot, rm.create_data(robot), q)
    L = rd.standing_geometry(rover, pipe, com, 0.0).L
    return model.mass * model.g * L, model.inertia(L), pipe.radius / rover.wheel_radius


def torque_bound(wheel_torque_limit: float) -> TorqueBound:
    """The bound for equivalent wheels limited to ``wheel_torque_limit`` [N m] each."""
    mgl, inertia, ratio = _folded_model()
    moment = 2.0 * ratio * wheel_torque_limit
    star = math.asin(min(1.0, moment / mgl))
    return TorqueBound(wheel_torque_limit, star, inertia, mgl)
