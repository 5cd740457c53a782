"""Rover-pipe geometry of Section 6 (Fig. 5): theta, L, L_1, theta_s and gamma_s from the CoM.

Everything lives in the sagittal plane, as 2-vectors (y, z) of W.  O is the support pipe's centre,
C_0 the whole robot's CoM, P_k the contact point of equivalent wheel k on the pipe.

Wheel pairing (decision, docs/CONVENTIONS.md): equivalent wheel 1 is the +y pair of S and carries
tau_w1; wheel 2 is the -y pair and carries tau_w2.  Following the paper's Sec. 6 text ("L_1,dx, L_1,sx
the distances from C_0 to the first and second wheel") wheel 1 is "dx" and wheel 2 is "sx"; this is the
pairing eq. (6) (tau_w1 with theta_s,dx) and eq. (8) (tau_w1's bound proportional to L_1,sx, the lever
rule: a support carries load in proportion to the CoM's distance from the OTHER support) agree on.

Angles:
- theta: angle of C_0 - O from the vertical, positive about +x (the rover_roll axis):
  C_0 - O = L (-sin theta, cos theta).  Gravity then drives theta-dot-dot = +g sin(theta) / L (eq. 6).
- theta_s,k: unsigned angle at O between C_0 - O and P_k - O.
- gamma_s,k: unsigned angle at C_0 between O - C_0 and P_k - C_0 (half-cone of support on side k).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from piperack.core.params import PipeParams, RoverParams


@dataclass(frozen=True)
class RoverPipeGeometry:
    """Geometry-dependent parameters of eqs. (6)-(8) at one instant (lengths m, angles rad)."""

    theta: float
    L: float
    L1_dx: float
    L1_sx: float
    theta_s_dx: float
    theta_s_sx: float
    gamma_s_dx: float
    gamma_s_sx: float
    contact_dx: np.ndarray  # P_1 (wheel 1, +y side of S), (y, z) in W
    contact_sx: np.ndarray  # P_2 (wheel 2, -y side of S), (y, z) in W

    @property
    def gamma_s(self) -> float:
        """gamma_s = (gamma_s,dx + gamma_s,sx) / 2 (below eq. 7)."""
        return 0.5 * (self.gamma_s_dx + self.gamma_s_sx)


_NEXT, _PREV = np.array([1, 2, 0]), np.array([2, 0, 1])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The cross product a x b over the last axis of (3,) or (k, 3) arrays.

    The same products and differences as np.cross, so bit-identical to it, without its axis handling:
    np.cross costs 30 µs for two 3-vectors here, this 4 µs (a fifth of the plant's CPU per period went
    to np.cross in the contact sensors).
    """
    return a.take(_NEXT, -1) * b.take(_PREV, -1) - a.take(_PREV, -1) * b.take(_NEXT, -1)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b))


def rotate(roll: float, v: np.ndarray) -> np.ndarray:
    """Rotate a sagittal (y, z) vector by ``roll`` about +x."""
    c, s = math.cos(roll), math.sin(roll)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def com_angle(com: np.ndarray, center: np.ndarray) -> float:
    """The angle theta = atan2 of C_0 - O from the vertical (positive about +x)."""
    d = np.asarray(com, dtype=float)[:2] - np.asarray(center, dtype=float)[:2]
    return math.atan2(-d[0], d[1])


def com_angle_rate(d: np.ndarray, d_dot: np.ndarray) -> float:
    """The rate theta' of :func:`com_angle` from d = C_0 - O and its rate (y, z) [rad/s].

    theta' = (d_y d_z' - d_z d_y') / |d|^2, the derivative of atan2(-d_y, d_z).
    """
    return float((d[0] * d_dot[1] - d[1] * d_dot[0]) / (d @ d))


def roll_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The roll about +x [rad] of a unit quaternion (x, y, z, w): S's orientation in W (S only rolls)."""
    return math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x ** 2 + y ** 2))


def standing_height(rover: RoverParams, pipe: PipeParams) -> float:
    """Height of the S origin above the pipe axis at zero roll with every wheel touching the pipe [m]."""
    reach = pipe.radius + rover.wheel_radius
    if reach <= rover.wheel_y:
        raise ValueError('wheels too far apart to stand on the pipe')
    return math.sqrt(reach ** 2 - rover.wheel_y ** 2) - rover.wheel_z


def standing_pose(rover: RoverParams, pipe: PipeParams, roll: float) -> np.ndarray:
    """(y, z) of the S origin in W for the rover standing on ``pipe`` rolled by ``roll``."""
    return np.asarray(pipe.center) + rotate(roll, np.array([0.0, standing_height(rover, pipe)]))


def roll_for_theta(rover: RoverParams, pipe: PipeParams, com_in_s: np.ndarray, theta: float) -> float:
    """The rover roll that puts the whole-robot CoM (given in S) at angle ``theta`` while standing."""
    c = np.array([com_in_s[1], com_in_s[2] + standing_height(rover, pipe)])
    return theta - com_angle(c, np.zeros(2))


def wheel_centers(rover: RoverParams, origin: np.ndarray, roll: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres (y, z) in W of equivalent wheels 1 (+y of S) and 2 (-y of S)."""
    w1 = origin + rotate(roll, np.array([rover.wheel_y, rover.wheel_z]))
    w2 = origin + rotate(roll, np.array([-rover.wheel_y, rover.wheel_z]))
    return w1, w2


def rover_pipe_geometry(rover: RoverParams, pipe: PipeParams, origin: np.ndarray, roll: float,
                        com_in_s: np.ndarray) -> RoverPipeGeometry:
    """The Sec. 6 parameters of the rover at one pose.

    S at ``origin`` (y, z in W), rolled by ``roll``, and the whole-robot CoM ``com_in_s`` (3-vector in
    S).
    """
    origin = np.asarray(origin, dtype=float)
    center = np.asarray(pipe.center, dtype=float)
    c0 = origin + rotate(roll, np.asarray(com_in_s, dtype=float)[1:3])
    w1, w2 = wheel_centers(rover, origin, roll)
    p1 = center + pipe.radius * (w1 - center) / np.linalg.norm(w1 - center)
    p2 = center + pipe.radius * (w2 - center) / np.linalg.norm(w2 - center)
    up = c0 - center
    return RoverPipeGeometry(
        theta=com_angle(c0, center), L=float(np.linalg.norm(up)),
        L1_dx=float(np.linalg.norm(p1 - c0)), L1_sx=float(np.linalg.norm(p2 - c0)),
        theta_s_dx=_angle(up, p1 - center), theta_s_sx=_angle(up, p2 - center),
        gamma_s_dx=_angle(center - c0, p1 - c0), gamma_s_sx=_angle(center - c0, p2 - c0),
        contact_dx=p1, contact_sx=p2)
