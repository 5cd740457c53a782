"""The measured state of Section 6: x = [theta, theta_dot] of the whole-robot CoM about the support pipe.

The MPC's state (Sec. 6, Fig. 5) is the angle theta of C_0 - O from the vertical and its rate, where
C_0 is the whole robot's CoM and O the support pipe's centre.  Neither is measured directly: they
follow from the rover's pose and twist in W (odometry) and the arm's joints (the CoM moves in S with
the arm), with the sign conventions of :mod:`piperack.core.geometry`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piperack.core import geometry
from piperack.core import model as rm
from piperack.core.geometry import RoverPipeGeometry
from piperack.core.params import PipeParams, RoverParams


@dataclass(frozen=True)
class ComState:
    """x = [theta, theta_dot] of Sec. 6 and the geometry of eqs. (6)-(8), from one measurement."""

    theta: float
    theta_dot: float
    geometry: RoverPipeGeometry
    com_in_s: np.ndarray

    @property
    def x(self) -> np.ndarray:
        """The MPC's state vector [theta, theta_dot] [rad, rad/s]."""
        return np.array([self.theta, self.theta_dot])


def com_state(model: rm.RobotModel, data: rm.ModelData, rover: RoverParams, pipe: PipeParams,
              origin: np.ndarray, roll: float, origin_rate: np.ndarray, roll_rate: float,
              q: np.ndarray, dq: np.ndarray) -> ComState:
    """Theta and theta_dot of the whole-robot CoM C_0 about the support pipe (Sec. 6, Fig. 5).

    C_0 = o + R(roll) c(q) (sagittal, c the CoM in S);  C_0' = o' + roll' R(roll) E c + R(roll) J_c(q) q'
    with E the 90 deg rotation;  d = C_0 - O,  theta = atan2(-d_y, d_z),
    theta' = (d_y d_z' - d_z d_y') / |d|^2.

    Parameters
    ----------
    model, data
        The robot model and its workspace (``data`` is overwritten).
    rover, pipe
        The rover's wheel geometry and the support pipe.
    origin, roll, origin_rate, roll_rate
        Pose and twist of S in W: origin (y, z) [m], roll about +x [rad] and their rates.
    q, dq
        Arm joint positions [rad] and velocities [rad/s].

    Returns
    -------
    ComState
        theta, theta_dot, the geometry of eqs. (6)-(8) and C_0 in S.
    """
    com_s = rm.robot_com(model, data, q)
    com_rate_s = rm.robot_com_jacobian(model, data, q) @ dq
    geo = geometry.rover_pipe_geometry(rover, pipe, origin, roll, com_s)
    c = geometry.rotate(roll, com_s[1:3])
    c_dot = np.asarray(origin_rate, dtype=float) + roll_rate * np.array([-c[1], c[0]]) \
        + geometry.rotate(roll, com_rate_s[1:3])
    d = np.asarray(origin, dtype=float) + c - np.asarray(pipe.center, dtype=float)
    return ComState(geo.theta, geometry.com_angle_rate(d, c_dot), geo, com_s)
