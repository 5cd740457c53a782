"""The robot's transform tree for a 3D viewer: every URDF link placed from joint states and odometry.

The tree is the URDF's own: one transform per URDF joint, parent link -> child link, and ``world`` ->
the URDF root (``rack_anchor``, the identity: the plant places the anchor at the world origin).  The
rover's planar joints ``rover_y``, ``rover_z``, ``rover_roll`` take the odometry's y, z and roll (the
pose of ``rover_body`` in ``world``, which the plant publishes planar: x = 0, a roll about x only), so
``world`` -> ``rover_body`` composed along the tree is the odometry's pose; the wheels and the arm take
the joint states.

A joint's transform depends on its own value only: its origin (taken from Pinocchio's model of the
URDF, ``pin.buildModelFromUrdf`` on the file the plant loads) followed by the rotation about, or the
translation along, its axis.  :meth:`RobotFrames.poses` computes all of them at once with numpy (the
per-step path); :meth:`RobotFrames.placements` is Pinocchio's forward kinematics of the whole robot,
which they compose to (checked when the model is loaded, and by the tests).  Pure: no rclpy, no I/O
but reading the URDF.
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
        self._setup_poses(robot_axes(self.urdf_text))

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

    def _state_index(self, names: Sequence[str]) -> np.ndarray:
        """Where each of :attr:`state_joints` is in a joint-state message naming ``names`` (checked, and
        kept while the messages name the same joints in the same order)."""
        names = tuple(names)
        if names != self._order:
            self.check_joint_names(names)
            self._order = names
            self._index = np.array([names.index(n) for n in self.state_joints])
        return self._index

    def configuration(self, names: Sequence[str], positions: Sequence[float], y: float, z: float,
                      roll: float) -> np.ndarray:
        """Pinocchio's q of the whole robot: joint positions by name, the rover from (y, z, roll)."""
        values = np.asarray(positions, dtype=float)[self._state_index(names)]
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
        return [Transform(parent, child, (float(p[0]), float(p[1]), float(p[2])),
                          (float(p[3]), float(p[4]), float(p[5]), float(p[6])))
                for (parent, child), p in zip(self.pairs, self.poses(names, positions, y, z, roll))]

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        """(parent, child) of every transform of :meth:`poses`, in its row order."""
        return ((WORLD_FRAME, self.root), *((j.parent, j.child) for j in self.joints))

    def poses(self, names: Sequence[str], positions: Sequence[float], y: float, z: float,
              roll: float) -> np.ndarray:
        """(33, 7) array: translation and quaternion (x, y, z, w) of each transform of :attr:`pairs`."""
        values = np.empty(len(self._moving))
        values[self._state_slots] = np.asarray(positions, dtype=float)[self._state_index(names)]
        values[self._rover_slots] = (y, z, roll)
        return self._poses(values)

    def _poses(self, values: np.ndarray) -> np.ndarray:
        """The poses of the movable joints at ``values`` (in :attr:`_moving` order), the fixed ones."""
        out = self._fixed.copy()
        half = 0.5 * values * self._revolute
        c, s = np.cos(half), np.sin(half)
        rows = out[self._moving]
        # origin * motion: the rotation about the axis composes the quaternion, the translation along it
        # moves the origin (by R(origin) axis, zero for a revolute joint); the other is the identity.
        rows[:, :3] += self._shift * values[:, None]
        rows[:, 3:6] = c[:, None] * self._q0[:, :3] + s[:, None] * self._p
        rows[:, 6] = c * self._q0[:, 3] - s * self._d
        out[self._moving] = rows
        return out

    def _setup_poses(self, axes: dict[str, tuple[str, np.ndarray]]) -> None:
        """The constants of :meth:`_poses` from Pinocchio's placements at the zero configuration, checked
        against its forward kinematics at another one (a URDF it reads otherwise: ValueError)."""
        moving = [k + 1 for k, j in enumerate(self.joints) if j.kind != 'fixed']
        movable = [self.joints[k - 1].name for k in moving]
        self._moving = np.array(moving, dtype=np.intp)
        self._state_slots = np.array([movable.index(n) for n in self.state_joints], dtype=np.intp)
        self._rover_slots = np.array([movable.index(n) for n in ROVER_JOINTS], dtype=np.intp)
        kinds = [axes[n][0] for n in movable]
        unknown = sorted({k for k in kinds if k not in ('revolute', 'continuous', 'prismatic')})
        if unknown:
            raise ValueError(f'{self.urdf_path}: joint types {unknown} are not drawn')
        self._revolute = np.array([k != 'prismatic' for k in kinds], dtype=float)
        zero = {n: 0.0 for n in (*self.state_joints, *ROVER_JOINTS)}
        self._fixed = self._reference_poses(zero)
        axis = np.array([axes[n][1] for n in movable])
        q0 = self._fixed[self._moving, 3:]
        self._q0 = q0
        self._p = q0[:, 3:4] * axis + np.cross(q0[:, :3], axis)
        self._d = np.einsum('ij,ij->i', q0[:, :3], axis)
        rot = np.array([pin.Quaternion(w, x, y, z).toRotationMatrix() for x, y, z, w in q0])
        self._shift = np.einsum('ijk,ik->ij', rot, axis) * (1.0 - self._revolute)[:, None]
        check = {n: 0.3 + 0.1 * k for k, n in enumerate(sorted(zero))}
        values = np.empty(len(movable))
        values[self._state_slots] = [check[n] for n in self.state_joints]
        values[self._rover_slots] = [check[n] for n in ROVER_JOINTS]
        for (parent, child), mine, ref in zip(self.pairs, self._poses(values), self._reference_poses(check)):
            a = pin.SE3(pin.Quaternion(mine[6], *mine[3:6]).toRotationMatrix(), mine[:3])
            b = pin.SE3(pin.Quaternion(ref[6], *ref[3:6]).toRotationMatrix(), ref[:3])
            if not np.allclose(a.homogeneous, b.homogeneous, atol=1e-9):
                raise ValueError(f'{self.urdf_path}: {parent} -> {child} does not follow its joint\'s axis')

    def _reference_poses(self, values: dict[str, float]) -> np.ndarray:
        """The transforms of :attr:`pairs` by Pinocchio's forward kinematics (joint values by name)."""
        state = [values[n] for n in self.state_joints]
        placed = self.placements(self.configuration(self.state_joints, state, *(values[n] for n in ROVER_JOINTS)))
        rel = [pin.SE3.Identity()] + [placed[j.parent].actInv(placed[j.child]) for j in self.joints]
        return np.array([_pose(p) for p in rel])


def robot_axes(urdf_text: str) -> dict[str, tuple[str, np.ndarray]]:
    """Joint name -> (type, unit axis in the joint frame; URDF's default x) of a URDF text."""
    out = {}
    for j in ET.fromstring(urdf_text).findall('joint'):
        found = j.find('axis')
        axis = np.array([float(v) for v in (found.get('xyz', '1 0 0') if found is not None else '1 0 0').split()])
        out[str(j.get('name'))] = (str(j.get('type')), axis / np.linalg.norm(axis))
    return out


def _pose(pose: pin.SE3) -> np.ndarray:
    q = pin.Quaternion(pose.rotation)
    return np.array([*pose.translation, q.x, q.y, q.z, q.w])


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
