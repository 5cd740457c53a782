"""The robot in the sagittal plane (y, z of W), for drawings: arm chain, rover outline, probe force.

The rover rolls about the pipes' axis (x of W) and the arm's links move in and across that plane, so
the (y, z) projection is the paper's view of every figure.  Arm placement by the arm model's forward
kinematics (piperack.core.model: the arm with its base at S), then the rover pose (y, z, roll) of S in
W from the odometry.  Pure: numpy and Pinocchio only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piperack.core import geometry
from piperack.core import model as rm
from piperack.core.params import RoverParams


@dataclass(frozen=True)
class SagittalPose:
    """One instant of the robot in (y, z) of W [m]: the arm's joint origins and the tip (last row), the
    rover body's corners, the wheels' centres and the probe's z axis (the probing direction)."""

    arm: np.ndarray          # (n + 1, 2)
    body: np.ndarray         # (4, 2)
    wheels: np.ndarray       # (2, 2): side 1 and side 2 (front and rear coincide in this view)
    probe_axis: np.ndarray   # (2,) unit vector, in the plane


def _place(pose: np.ndarray, points_s: np.ndarray) -> np.ndarray:
    """(y, z) in S -> (y, z) in W for the rover at ``pose`` = (y, z, roll)."""
    origin = np.asarray(pose[:2], dtype=float)
    return np.array([origin + geometry.rotate(pose[2], p) for p in points_s])


def arm_chain_yz(model: rm.RobotModel, mdata: rm.ModelData, q: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Joint origins and the probe tip of the arm, (y, z) in W, for arm joints ``q`` and the rover
    pose ``pose`` = (y, z, roll) of S in W."""
    rm.forward_kinematics(model, mdata, q)
    points = [mdata.arm.oMi[i].translation for i in range(1, model.arm.njoints)]
    points.append(mdata.arm.oMf[model.ee_frame].translation)
    return _place(pose, np.array([p[1:3] for p in points]))


def sagittal_pose(model: rm.RobotModel, mdata: rm.ModelData, rover: RoverParams, q: np.ndarray,
                  pose: np.ndarray) -> SagittalPose:
    """The robot at arm joints ``q`` and rover pose ``pose`` = (y, z, roll) in the sagittal plane."""
    arm = arm_chain_yz(model, mdata, q, pose)
    axis_s = mdata.arm.oMf[model.ee_frame].rotation[1:3, 2]   # probe z in S, after the FK above
    half_w, half_h = rover.body_size[1] / 2, rover.body_size[2] / 2
    body = _place(pose, np.array([(-half_w, -half_h), (half_w, -half_h), (half_w, half_h), (-half_w, half_h)]))
    wheels = _place(pose, np.array([(rover.wheel_y, rover.wheel_z), (-rover.wheel_y, rover.wheel_z)]))
    axis = geometry.rotate(pose[2], axis_s)
    norm = float(np.linalg.norm(axis))
    return SagittalPose(arm, body, wheels, axis / norm if norm > 0 else np.zeros(2))


def frame_times(t_start: float, t_end: float, fps: float) -> np.ndarray:
    """The instants of a video of [t_start, t_end] at ``fps`` played at real speed: t_start + k / fps,
    every one within the run (so frames / fps is the run's duration, to one frame)."""
    if not fps > 0.0:
        raise ValueError(f'fps must be > 0, got {fps}')
    if not t_end >= t_start:
        raise ValueError(f'empty time range [{t_start}, {t_end}]')
    count = int(np.floor((t_end - t_start) * fps + 1e-9)) + 1
    return t_start + np.arange(count) / fps


def sample_index(times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the newest sample of ``times`` (increasing) at or before each ``t`` (the first if none)."""
    return np.clip(np.searchsorted(times, t, side='right') - 1, 0, len(times) - 1)
