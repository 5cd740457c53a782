"""The PyBullet world: the pipe rack and the robot from a world's URDFs (a run's RUN_DIR/world, or the
package's urdf/), set up for torque control.

Modelling decisions (measured: docs/PLANT.md; the plant facts they rest on: docs/ROBOT.md):
- pipes collide as long capsules, wheels as spheres of the wheel radius: smooth single-point contacts;
- ``enableConeFriction=0`` (pyramid friction, exact Coulomb limit), restitution 0, rolling and spinning
  friction 0; PyBullet multiplies the two bodies' coefficients, so the pipes get 1.0 and the wheels mu;
- each side's front and rear wheels are coupled by a JOINT_GEAR constraint (equal spin), so each side
  acts as one equivalent wheel: four independent rigid wheels share the load indeterminately and the
  unloaded one spins up and kicks the rover off;
- the URDF's inertias are used (URDF_USE_INERTIA_FROM_FILE) and PyBullet's default link damping is
  removed, so PyBullet and Pinocchio simulate the same rigid bodies;
- every joint's default velocity motor is disabled (force 0) except on the arm joints, where a velocity
  motor to zero speed with maximum force ``joint_friction`` is PyBullet's Coulomb joint friction.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from piperack import resources
from piperack.core.model import ROVER_JOINTS, WHEEL_JOINTS
from piperack.sim.params import PlantParams
from piperack.urdf import PROBE_TIP_FRAME, ROVER_FRAME

SUPPORT_PIPE = 'support_pipe'
INSPECTED_PIPE = 'inspected_pipe'
PROBE_LINK = 'arm_link_21'
ROVER_BODY_LINKS = (ROVER_FRAME, 'bogie_1', 'bogie_2', 'base_plate')
# Gear ratio r of PyBullet's JOINT_GEAR enforces qdot_parent + r * qdot_child = 0: r = -1 gives equal spin.
GEAR_RATIO = -1.0
GEAR_MAX_FORCE = 1.0e4
HOLD_FORCE = 1.0e5
RESTING_PENETRATION = 1.0e-5   # steady wheel-pipe penetration of PyBullet's contact solver [m]
MAX_JOINT_VELOCITY = 1000.0   # PyBullet's default clamp (100 rad/s) would cap a free-spinning wheel


@dataclass(frozen=True)
class World:
    """Handles of one PyBullet world (ids are PyBullet's; joint index = child link index)."""

    client: int
    robot: int
    rack: int
    link: dict[str, int]              # robot link name -> link index
    rack_link: dict[str, int]         # pipe name -> rack link index
    rover_joints: tuple[int, ...]     # rover_y, rover_z, rover_roll
    wheel_joints: tuple[int, ...]     # wheel_1_front, wheel_1_rear, wheel_2_front, wheel_2_rear
    arm_joints: tuple[int, ...]       # arm_joint_1..n
    arm_joint_names: tuple[str, ...]
    gears: tuple[int, ...]            # gear constraint ids, side 1 then side 2

    @property
    def probe_link(self) -> int:
        return self.link[PROBE_LINK]

    @property
    def probe_tip_link(self) -> int:
        return self.link[PROBE_TIP_FRAME]

    @property
    def rover_body_links(self) -> tuple[int, ...]:
        return tuple(self.link[n] for n in ROVER_BODY_LINKS)

    @property
    def wheel_links(self) -> tuple[int, ...]:
        return self.wheel_joints

    @property
    def all_joints(self) -> tuple[int, ...]:
        return self.rover_joints + self.wheel_joints + self.arm_joints


def build_world(params: PlantParams, client: int | None = None, robot_urdf=None, rack_urdf=None) -> World:
    """Load rack and robot and configure them, in ``client`` after ``resetSimulation`` (a rebuilt world
    is bit-identical to a fresh one, and a GUI window survives resets) or in a new client (GUI if
    ``params.gui``, else DIRECT)."""
    if client is None:
        client = p.connect(p.GUI if params.gui else p.DIRECT)
    else:
        p.resetSimulation(physicsClientId=client)
    kw = dict(physicsClientId=client)
    p.setGravity(0.0, 0.0, -9.81, **kw)
    p.setPhysicsEngineParameter(fixedTimeStep=params.time_step, numSolverIterations=params.solver_iterations,
                                numSubSteps=0, enableConeFriction=0, deterministicOverlappingPairs=1, **kw)
    # The rack first: the contact-force sign convention of sensors.py relies on this order.
    rack = p.loadURDF(str(rack_urdf or resources.rack_urdf_path()), useFixedBase=True, **kw)
    robot = p.loadURDF(str(robot_urdf or resources.robot_urdf_path()), useFixedBase=True,
                       flags=p.URDF_USE_INERTIA_FROM_FILE, **kw)
    link, joint = {}, {}
    for j in range(p.getNumJoints(robot, **kw)):
        info = p.getJointInfo(robot, j, **kw)
        joint[info[1].decode()] = j
        link[info[12].decode()] = j
    rack_link = {p.getJointInfo(rack, j, **kw)[12].decode(): j for j in range(p.getNumJoints(rack, **kw))}
    arm_names = tuple(sorted((n for n in joint if n.startswith('arm_joint_')), key=lambda n: int(n[10:])))
    world = World(client=client, robot=robot, rack=rack, link=link, rack_link=rack_link,
                  rover_joints=tuple(joint[n] for n in ROVER_JOINTS),
                  wheel_joints=tuple(joint[n] for n in WHEEL_JOINTS),
                  arm_joints=tuple(joint[n] for n in arm_names), arm_joint_names=arm_names,
                  gears=_couple_wheels(robot, [joint[n] for n in WHEEL_JOINTS], client))
    _set_contact_dynamics(world, params)
    _set_motors(world, params)
    return world


def _couple_wheels(robot: int, wheels: list[int], client: int) -> tuple[int, ...]:
    gears = []
    for front, rear in (wheels[0:2], wheels[2:4]):
        c = p.createConstraint(robot, front, robot, rear, p.JOINT_GEAR, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                               [0.0, 0.0, 0.0], physicsClientId=client)
        p.changeConstraint(c, gearRatio=GEAR_RATIO, maxForce=GEAR_MAX_FORCE, physicsClientId=client)
        gears.append(c)
    return tuple(gears)


def _set_contact_dynamics(world: World, params: PlantParams) -> None:
    kw = dict(physicsClientId=world.client)
    no_extra = dict(restitution=0.0, rollingFriction=0.0, spinningFriction=0.0, **kw)
    for j in world.rack_link.values():
        p.changeDynamics(world.rack, j, lateralFriction=1.0, **no_extra)
    wheels = set(world.wheel_links)
    # PyBullet 3.2.7 silently drops some settings when a changeDynamics call mixes contact and
    # joint/damping keywords (the link friction stays at 0.5): one call per group, damping (a
    # whole-multibody setting) on the base only.
    p.changeDynamics(world.robot, -1, linearDamping=0.0, angularDamping=0.0, **kw)
    for j in range(-1, p.getNumJoints(world.robot, **kw)):
        p.changeDynamics(world.robot, j, lateralFriction=params.mu if j in wheels else params.arm_mu,
                         **no_extra)
        if j >= 0:
            p.changeDynamics(world.robot, j, jointDamping=0.0, **kw)
            p.changeDynamics(world.robot, j, maxJointVelocity=MAX_JOINT_VELOCITY, **kw)


def _set_motors(world: World, params: PlantParams) -> None:
    """Disable the default velocity motors (arm joints keep one as Coulomb friction); optionally hold
    the rover."""
    kw = dict(physicsClientId=world.client)
    rover = list(world.rover_joints + world.wheel_joints)
    hold = HOLD_FORCE if params.hold_rover else 0.0
    p.setJointMotorControlArray(world.robot, rover, p.VELOCITY_CONTROL, targetVelocities=[0.0] * len(rover),
                                forces=[hold] * len(rover), **kw)
    arm = list(world.arm_joints)
    p.setJointMotorControlArray(world.robot, arm, p.VELOCITY_CONTROL, targetVelocities=[0.0] * len(arm),
                                forces=[params.joint_friction] * len(arm), **kw)


def place(world: World, rover: np.ndarray, wheels: np.ndarray, arm: np.ndarray,
          rover_rate: np.ndarray | None = None, wheel_rate: np.ndarray | None = None) -> None:
    """Set joint positions (rover y, z, roll; wheel angles; arm joints) and velocities (rover y', z'
    [m/s], roll' [rad/s]; wheel rates [rad/s]; zero when not given, and always zero for the arm)."""
    kw = dict(physicsClientId=world.client)
    rates = (np.zeros(len(world.rover_joints)) if rover_rate is None else rover_rate,
             np.zeros(len(world.wheel_joints)) if wheel_rate is None else wheel_rate,
             np.zeros(len(world.arm_joints)))
    for idx, vals, dvals in zip((world.rover_joints, world.wheel_joints, world.arm_joints), (rover, wheels, arm),
                                rates):
        for j, v, dv in zip(idx, vals, dvals):
            p.resetJointState(world.robot, j, float(v), float(dv), **kw)


def disconnect(world: World) -> None:
    if p.isConnected(world.client):
        p.disconnect(world.client)
