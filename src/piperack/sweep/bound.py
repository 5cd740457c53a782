"""The region of attraction the wheels' torque box allows: the bound beside the Case 1 map.

With the arm folded and at rest the MPC's model is I(L) theta'' = m g L sin(theta) + (R_p/R_w)(tau_w1 +
tau_w2), |tau_wj| <= tau_max (eq. 9).  The largest restoring moment is M = 2 (R_p/R_w) tau_max; it holds
the rover statically up to theta* = asin(M / (m g L)).  A state is recoverable when braking with M
stops the rover before theta* (the stable manifold of the saddle at theta*, the same for -theta*):

    theta' <= sign(theta* - theta) sqrt(2/I (M (theta* - theta) - m g L (cos theta - cos theta*)))

for every theta (signed): the set lies between the two saddles' stable manifolds.  The slip constraint (8)
and the |theta| <= 20 deg state bound of eq. (9) can only shrink this set: it is an upper bound of what
any controller with these wheels recovers.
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

    def _braking_energy(self, theta: np.ndarray) -> np.ndarray:
        """2/I of the energy braking with -M removes before theta* [rad^2/s^2]: from
        I theta'' = m g L sin(theta) - M, (1/2) I theta'^2 = M (theta* - theta) - m g L (cos theta - cos theta*)."""
        star = self.hold_angle_rad
        e = self.moment * (star - theta) - self.gravity_moment * (np.cos(theta) - math.cos(star))
        return np.maximum(2.0 * e / self.inertia, 0.0)

    def upper_rate(self, theta: np.ndarray) -> np.ndarray:
        """The largest theta' [rad/s] recoverable at theta [rad]: the stable manifold of the saddle at
        +theta* (positive below theta*, negative beyond it: there the rover must already move back)."""
        theta = np.asarray(theta, dtype=float)
        return np.where(theta <= self.hold_angle_rad, 1.0, -1.0) * np.sqrt(self._braking_energy(theta))

    def lower_rate(self, theta: np.ndarray) -> np.ndarray:
        """The smallest recoverable theta' [rad/s] at theta (the mirror image of :meth:`upper_rate`)."""
        return -self.upper_rate(-np.asarray(theta, dtype=float))

    def recoverable(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        """True where (theta [rad], theta' [rad/s]) lies inside the bound."""
        theta, theta_dot = np.broadcast_arrays(np.asarray(theta, float), np.asarray(theta_dot, float))
        return (self.lower_rate(theta) <= theta_dot) & (theta_dot <= self.upper_rate(theta))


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
