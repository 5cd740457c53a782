"""The robot's transform tree for a 3D viewer: every URDF link placed from joint states and odometry.

Forward kinematics by Pinocchio on the whole-robot model of the URDF (``pin.buildModelFromUrdf``, the
same file the plant loads).  The tree is the URDF's own: one transform per URDF joint, parent link ->
child link, and ``world`` -> the URDF root (``rack_anchor``, the identity: the plant places the anchor
at the world origin).  The rover's planar joints ``rover_y``, ``rover_z``, ``rover_roll`` take the
odometry's y, z and roll (the pose of ``rover_body`` in ``world``, which the plant publishes planar:
x = 0, a roll about x only), so ``world`` -> ``rover_body`` composed along the tree is the odometry's
pose; the wheels and the arm take the joint states.  Pure: no rclpy, no I/O but reading the URDF.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin

from piperack import resources
from piperack.core.model import ROVER_JOINTS

WORLD_FRAME = 'world'


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` of a URDF: its name, type and the links it connects."""

    name: str
    kind: str
    parent: str
    child: str


@dataclass(frozen=True)
class Transform:
    """Pose of ``child`` in ``parent``: translation [m] and unit quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


def urdf_joints(urdf_text: str, where: str = 'URDF') -> tuple[str, tuple[UrdfJoint, ...]]:
    """(root link, joints) of a URDF text; ValueError naming ``where`` if it is not a URDF tree."""
    try:
        robot = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise ValueError(f'{where}: not XML ({exc})') from None
    links = [link.get('name') for link in robot.findall('link')]
    joints = []
    for j in robot.findall('joint'):
        parent, child = j.find('parent'), j.find('child')
        if parent is None or child is None:
            raise ValueError(f'{where}: joint {j.get("name")!r} lacks <parent> or <child>')
        joints.append(UrdfJoint(str(j.get('name')), str(j.get('type')), str(parent.get('link')),
                                str(child.get('link'))))
    children = {j.child for j in joints}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise ValueError(f'{where}: expected one root link, found {roots}')
    return str(roots[0]), tuple(joints)


class RobotFrames:
    """Transforms of every URDF link for one robot state (see the module docstring).

    ``joint_names`` of the joint states must name exactly the URDF's movable joints other than the
    rover's planar ones (the plant's ``/joint_states``: the arm and the four wheels); anything else is
    a ValueError naming the joints that do not match.
    """

    def __init__(self, urdf_path: str | Path | None = None) -> None:
        self.urdf_path = Path(urdf_path) if urdf_path is not None else resources.robot_urdf_path()
        self.urdf_text = self.urdf_path.read_text()
        self.root, self.joints = urdf_joints(self.urdf_text, str(self.urdf_path))
        self.model = pin.buildModelFromUrdf(str(self.urdf_path))
        self.data = self.model.createData()
        missing = [n for n in ROVER_JOINTS if not self.model.existJointName(n)]
        if missing:
            raise ValueError(f'{self.urdf_path}: no rover joint(s) {missing}: not the piperack robot')
        self._rover_q = [self.model.joints[self.model.getJointId(n)].idx_q for n in ROVER_JOINTS]
        self.state_joints = tuple(n for n in self.model.names[1:] if n not in ROVER_JOINTS)
        self._link_frame = {name: self.model.getFrameId(name, pin.BODY)
                            for name in {self.root, *(j.child for j in self.joints)}}
        self._order: tuple[str, ...] = ()
        self._index: np.ndarray = np.zeros(0, dtype=int)

    @property
    def links(self) -> tuple[str, ...]:
        """Every link of the URDF, root first."""
        return (self.root, *(j.child for j in self.joints))

    def check_joint_names(self, names: Sequence[str], where: str = 'joint states') -> None:
        """ValueError unless ``names`` are exactly the URDF's joints a joint state must carry."""
        unknown = sorted(set(names) - set(self.state_joints))
        missing = [n for n in self.state_joints if n not in set(names)]
        if unknown or missing or len(set(names)) != len(names):
            parts = [f'names joints the URDF does not have: {unknown}' if unknown else '',
                     f'lacks URDF joints {missing}' if missing else '',
                     'repeats a joint name' if len(set(names)) != len(names) else '']
            raise ValueError(f'{where} do not match the URDF {self.urdf_path.name}: '
                             + '; '.join(p for p in parts if p))

    def configuration(self, names: Sequence[str], positions: Sequence[float], y: float, z: float,
                      roll: float) -> np.ndarray:
        """Pinocchio's q of the whole robot: joint positions by name, the rover from (y, z, roll)."""
        names = tuple(names)
        if names != self._order:
            self.check_joint_names(names)
            self._order = names
            self._index = np.array([names.index(n) for n in self.state_joints])
        values = np.asarray(positions, dtype=float)[self._index]
        q = pin.neutral(self.model)
        for name, value in zip(self.state_joints, values):
            joint = self.model.joints[self.model.getJointId(name)]
            if joint.nq == 2:  # continuous joint (the wheels): (cos, sin) of the angle
                q[joint.idx_q:joint.idx_q + 2] = (np.cos(value), np.sin(value))
            else:
                q[joint.idx_q] = value
        q[self._rover_q] = (y, z, roll)
        return q

    def placements(self, q: np.ndarray) -> dict[str, pin.SE3]:
        """Pose of every link in ``world`` for configuration ``q``."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return {name: self.data.oMf[f] for name, f in self._link_frame.items()}

    def transforms(self, names: Sequence[str], positions: Sequence[float], y: float, z: float,
                   roll: float) -> list[Transform]:
        """One transform per link: ``world`` -> root, then parent link -> child link per URDF joint."""
        placed = self.placements(self.configuration(names, positions, y, z, roll))
        out = [_transform(WORLD_FRAME, self.root, pin.SE3.Identity())]
        for j in self.joints:
            out.append(_transform(j.parent, j.child, placed[j.parent].actInv(placed[j.child])))
        return out


def _transform(parent: str, child: str, pose: pin.SE3) -> Transform:
    t = pose.translation
    q = pin.Quaternion(pose.rotation)
    return Transform(parent, child, (float(t[0]), float(t[1]), float(t[2])),
                     (float(q.x), float(q.y), float(q.z), float(q.w)))


def compose(transforms: Sequence[Transform], frame: str) -> pin.SE3:
    """Pose of ``frame`` in ``world`` composed along ``transforms`` (one per child frame)."""
    by_child = {t.child: t for t in transforms}
    pose = pin.SE3.Identity()
    while frame != WORLD_FRAME:
        if frame not in by_child:
            raise KeyError(f'no transform to frame {frame!r}')
        t = by_child[frame]
        x, y, z, w = t.rotation
        pose = pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), np.array(t.translation)) * pose
        frame = t.parent
    return pose
