"""Sensors and ground truth of the PyBullet plant, read with batched PyBullet calls.

Frames: W (world), S (``rover_body``), B (``probe_tip``, z = probing direction).  Wrenches [force;
torque] (Pinocchio order).  Sagittal quantities are (y, z) of W and the roll about +x.

- Joint positions / velocities: one ``getJointStates`` over every actuated and passive joint.
- Probe wrench: sum over the probe link's contact points with the pipes of normal + two friction forces,
  moved to B's origin and expressed in B (the force the pipe exerts on the probe).
- Contact force sign: PyBullet gives the normal on B pointing to A but keeps the friction directions of
  its internal pair order (the body created first is the pair's first body).  The rack is loaded first
  and queried as A, so ``f_A = N n + f1 d1 + f2 d2`` is the force on the rack and the force on the
  robot is its opposite (checked by the static-equilibrium test).
- Per equivalent wheel (the +y pair = wheel 1, the -y pair = wheel 2): normal force = sum over its two
  wheels, slip = normal-force-weighted tangential speed of the wheel material at the contact points,
  signed along t = x × n (the direction of positive rover roll), in contact if any normal force > 0.
- theta truth: from the whole-robot CoM and CoM velocity of Pinocchio's full model evaluated at
  PyBullet's joint state (one CoM pass; the URDF is common to both libraries).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pybullet as p

from piperack.core import model as rm
from piperack.core.avoidance import Skeleton, min_clearances
from piperack.core.geometry import com_angle, com_angle_rate, cross
from piperack.core.model import RobotModel
from piperack.core.params import RackParams
from piperack.sim.world import World

X_AXIS = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True)
class JointState:
    """Every joint of the robot in World order: rover (3), wheels (4), arm (n)."""

    position: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class ContactPoint:
    """One robot-pipe contact point: force on the robot, in W."""

    link: str
    pipe: str
    position: np.ndarray   # on the robot, W [m]
    normal: np.ndarray     # unit, from the pipe to the robot, W
    normal_force: float    # [N]
    force: np.ndarray      # normal + friction force on the robot, W [N]


@dataclass(frozen=True)
class WheelTruth:
    """Ground truth for one equivalent wheel."""

    normal_force: float   # [N]
    force: np.ndarray     # total contact force on the side's two wheels, W [N]
    slip: float           # tangential slip speed at the contact, signed along x × n [m/s]
    in_contact: bool


@dataclass(frozen=True)
class ContactReport:
    """Every robot-pipe contact of one instant, classified."""

    wheels: tuple[WheelTruth, WheelTruth]
    probe: tuple[ContactPoint, ...]
    arm: tuple[ContactPoint, ...]       # every arm link (probe included) touching a pipe
    rover_body: tuple[ContactPoint, ...]


def read_joints(world: World) -> JointState:
    states = p.getJointStates(world.robot, world.all_joints, physicsClientId=world.client)
    return JointState(np.array([s[0] for s in states]), np.array([s[1] for s in states]))


def _link_names(world: World) -> dict[int, str]:
    return {i: n for n, i in world.link.items()}


class ContactSensor:
    """Reads and classifies the robot-pipe contacts (one ``getContactPoints`` and one ``getLinkStates``)."""

    def __init__(self, world: World):
        self.world = world
        self._names = _link_names(world)
        self._pipe_names = {i: n for n, i in world.rack_link.items()}
        self._wheel_side = {world.wheel_links[k]: k // 2 for k in range(4)}
        self._arm = set(world.arm_joints)
        self._rover = set(world.rover_body_links)

    def read(self) -> ContactReport:
        w = self.world
        raw = p.getContactPoints(bodyA=w.rack, bodyB=w.robot, physicsClientId=w.client)
        wheel_states = p.getLinkStates(w.robot, w.wheel_links, computeLinkVelocity=1,
                                       physicsClientId=w.client)
        normal = np.zeros(2)
        total = np.zeros((2, 3))
        slip_weighted = np.zeros(2)
        probe, arm, body = [], [], []
        for c in raw:
            link = c[4]
            n = -np.asarray(c[7])            # from the pipe to the robot
            fn = c[9]
            force = -(fn * np.asarray(c[7]) + c[10] * np.asarray(c[11]) + c[12] * np.asarray(c[13]))
            position = np.asarray(c[6])
            side = self._wheel_side.get(link)
            if side is not None:
                st = wheel_states[w.wheel_links.index(link)]
                v = np.asarray(st[6]) + cross(np.asarray(st[7]), position - np.asarray(st[0]))
                normal[side] += fn
                total[side] += force
                slip_weighted[side] += fn * float(v @ cross(X_AXIS, n))
                continue
            if c[8] > 0.0:
                continue                     # within the contact margin but not touching
            point = ContactPoint(self._names[link], self._pipe_names.get(c[3], str(c[3])), position, n, fn,
                                 force)
            if link in self._arm:
                arm.append(point)
                if link == w.probe_link:
                    probe.append(point)
            elif link in self._rover:
                body.append(point)
        wheels = tuple(WheelTruth(float(normal[k]), total[k],
                                  float(slip_weighted[k] / normal[k]) if normal[k] > 0 else 0.0,
                                  bool(normal[k] > 0.0)) for k in range(2))
        return ContactReport(wheels, tuple(probe), tuple(arm), tuple(body))


def probe_wrench(points: tuple[ContactPoint, ...], tip_position: np.ndarray, tip_rotation: np.ndarray
                 ) -> np.ndarray:
    """Wrench [f; tau] the pipes exert on the probe, at B's origin, expressed in B [N, N m]."""
    f = np.zeros(3)
    tau = np.zeros(3)
    for c in points:
        f += c.force
        tau += cross(c.position - tip_position, c.force)
    return np.concatenate([tip_rotation.T @ f, tip_rotation.T @ tau])


def link_pose(world: World, link: int) -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation) of a link's URDF frame in W."""
    st = p.getLinkState(world.robot, link, computeForwardKinematics=1, physicsClientId=world.client)
    return np.asarray(st[4]), np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)


class CenterOfMass:
    """Whole-robot CoM and its velocity in W from the joint state, through Pinocchio's full model."""

    def __init__(self, model: RobotModel, world: World):
        self.full = model.full
        self.data = self.full.createData()
        full = self.full
        names = ('rover_y', 'rover_z', 'rover_roll') + tuple(
            f'wheel_{s}_{q}' for s in (1, 2) for q in ('front', 'rear')) + world.arm_joint_names
        ids = [full.getJointId(n) for n in names]
        self._q_index = [full.idx_qs[i] for i in ids]
        self._v_index = np.array([full.idx_vs[i] for i in ids])
        self._unbounded = [full.nqs[i] == 2 for i in ids]
        self.q = pin.neutral(full)
        self.v = np.zeros(full.nv)

    def to_pinocchio(self, js: JointState) -> tuple[np.ndarray, np.ndarray]:
        """World-order joint state -> Pinocchio (q, v) of the full model (wheels as cos/sin)."""
        for k, (iq, two) in enumerate(zip(self._q_index, self._unbounded)):
            a = js.position[k]
            if two:
                self.q[iq], self.q[iq + 1] = np.cos(a), np.sin(a)
            else:
                self.q[iq] = a
        self.v[self._v_index] = js.velocity
        return self.q, self.v

    def __call__(self, js: JointState) -> tuple[np.ndarray, np.ndarray]:
        q, v = self.to_pinocchio(js)
        c = pin.centerOfMass(self.full, self.data, q, v)
        return np.array(c), np.array(self.data.vcom[0])


def theta_from_com(com: np.ndarray, vcom: np.ndarray, center: np.ndarray) -> tuple[float, float]:
    """theta = atan2(-(c_y - O_y), c_z - O_z) (core.geometry.com_angle) and its rate [rad, rad/s]."""
    return com_angle(com[1:], center), com_angle_rate(com[1:3] - np.asarray(center)[:2], vcom[1:3])


def skeleton_clearances(model: RobotModel, data: rm.ModelData, skeleton: Skeleton, rack: RackParams,
                        arm_position: np.ndarray, rover_pose: np.ndarray) -> tuple[float, float]:
    """(min arm-pipe, min arm-arm clearance) [m] of the avoidance skeleton (piperack.core.avoidance) at
    the plant's arm configuration and TRUE rover pose (y, z, roll): the truth fields
    ``min_obstacle_distance_m`` and ``min_self_distance_m``, from the same capsules the controller
    avoids with, without its measurement noise on the rover."""
    arm, d = model.arm, data.arm
    pin.forwardKinematics(arm, d, arm_position)
    pin.updateFramePlacements(arm, d)
    tip = d.oMf[model.ee_frame].translation
    y, z, roll = rover_pose
    R = rm.rover_rotation(float(roll))
    pipes = np.array([(R.T @ (np.array([0.0, *p.center]) - np.array([0.0, y, z])))[1:]
                      for p in (rack.support, rack.inspected)])
    radius = np.array([rack.support.radius, rack.inspected.radius])
    return min_clearances(d, tip, skeleton, pipes, radius)
