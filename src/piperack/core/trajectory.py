"""The desired E-E motion exchanged between the planner (Sec. 5) and the hybrid controller (Sec. 7).

A sample carries what eq. (13) needs at one instant: the desired pose T_b,d, its twist v_b,d and the
twist's time derivative, all in one frame (``frame``: ``'world'`` for W or ``'rover'`` for S).
Twists are [v; w] (Pinocchio order), v the velocity of the frame origin, w the angular velocity,
both expressed in ``frame`` (the "local-world-aligned" convention).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class TrajectorySample:
    """The desired E-E motion at time ``t`` [s]: pose, twist and acceleration [v; w], in ``frame``."""

    t: float
    pose: pin.SE3
    twist: np.ndarray          # (6,) [v; w] in ``frame`` [m/s, rad/s]
    acceleration: np.ndarray   # (6,) d/dt of ``twist`` [m/s^2, rad/s^2]
    frame: str = 'world'

    def in_frame(self, T_frame_world: pin.SE3, name: str) -> 'TrajectorySample':
        """The same motion expressed in another frame F fixed to the world.

        Pose F<-B, and the twist and acceleration rotated into F (valid for a frame that is not moving;
        the hybrid controller accounts for the rover's own motion separately).
        """
        R = T_frame_world.rotation
        rot6 = np.zeros((6, 6))
        rot6[:3, :3] = R
        rot6[3:, 3:] = R
        return TrajectorySample(self.t, T_frame_world * self.pose, rot6 @ self.twist,
                                rot6 @ self.acceleration, name)
