"""Robot model of Section 4: the snake-like arm on the rover, from the one URDF, through Pinocchio.

The arm model has its base fixed at the rover frame S (the paper's decentralised view: the rover's
motion enters only through the direction of gravity in S).  It is the full URDF model with the rover's
planar joints and wheels locked at zero, so "world" of the arm model is S; the locked rover bodies are
lumped into the universe inertia, which gives the rover's own mass and CoM in S.

Conventions: Pinocchio orders twists and wrenches [linear; angular] (the paper, following Modern
Robotics, writes [angular; linear]); piperack uses Pinocchio's order everywhere.  ``spatial`` quantities
are expressed in S at S's origin (the paper's J^s), ``body`` ones in the probe-tip frame B (J_b).

Pinocchio idiom: an immutable :class:`RobotModel` plus a reusable :class:`ModelData` workspace, and
functions ``algo(model, data, ...)``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from piperack import resources

GRAVITY = 9.81
ROVER_JOINTS = ('rover_y', 'rover_z', 'rover_roll')
WHEEL_JOINTS = ('wheel_1_front', 'wheel_1_rear', 'wheel_2_front', 'wheel_2_rear')
EE_FRAME = 'probe_tip'

# The arm's rest configuration "wrapped around the rover" (the authors' code; docs/ROBOT.md), rad, arm_joint_1..21.
REST_CONFIGURATION = (1.617292, 0.0, -1.048558, -0.685437, -0.685600, -0.187654, 0.145120, 0.819120,
                      0.684239, 0.673976, 0.611773, 0.476894, 0.103673, 0.145142, -0.093410, 0.414690,
                      0.041469, 0.031206, -0.031206, 0.146241, 0.0)
# The paper's initial CoM angle of Cases 1 and 2 [rad].
CASE1_THETA0 = -0.1745


@dataclass(frozen=True)
class RobotModel:
    """Immutable description built from the URDF.  Do not mutate ``arm`` or ``full``."""

    arm: pin.Model
    full: pin.Model
    ee_frame: int
    joint_names: tuple[str, ...]
    rover_mass: float
    rover_com: np.ndarray  # rover CoM in S [m]
    arm_mass: float        # sum of the arm links' masses [kg]
    lower: np.ndarray
    upper: np.ndarray
    effort_limit: np.ndarray
    velocity_limit: np.ndarray
    urdf_path: Path

    @property
    def n(self) -> int:
        """Number of arm joints (the paper's n = 21)."""
        return self.arm.nv

    @property
    def total_mass(self) -> float:
        """Whole robot mass m [kg] (rover + arm)."""
        return self.rover_mass + self.arm_mass


@dataclass
class ModelData:
    """Reusable Pinocchio workspace for one :class:`RobotModel` (one per thread/controller)."""

    arm: pin.Data
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -GRAVITY]))


def load_robot_model(urdf_path: str | Path | None = None) -> RobotModel:
    """Build the arm and whole-robot models from the URDF (default: the package's ``piperack.urdf``)."""
    path = Path(urdf_path) if urdf_path is not None else resources.robot_urdf_path()
    full = pin.buildModelFromUrdf(str(path))
    locked = [full.getJointId(n) for n in ROVER_JOINTS + WHEEL_JOINTS]
    if any(j >= full.njoints for j in locked):
        raise ValueError(f'{path}: missing rover or wheel joints {ROVER_JOINTS + WHEEL_JOINTS}')
    arm = pin.buildReducedModel(full, locked, pin.neutral(full))
    if not arm.existFrame(EE_FRAME):
        raise ValueError(f'{path}: no frame "{EE_FRAME}"')
    base = arm.inertias[0]
    return RobotModel(
        arm=arm, full=full, ee_frame=arm.getFrameId(EE_FRAME),
        joint_names=tuple(arm.names[1:]), rover_mass=float(base.mass), rover_com=np.array(base.lever),
        arm_mass=float(sum(arm.inertias[i].mass for i in range(1, arm.njoints))),
        lower=np.array(arm.lowerPositionLimit), upper=np.array(arm.upperPositionLimit),
        effort_limit=np.array(arm.effortLimit), velocity_limit=np.array(arm.velocityLimit),
        urdf_path=path)


def create_data(model: RobotModel) -> ModelData:
    """A fresh Pinocchio data workspace for ``model`` (one per user: the calls mutate it)."""
    return ModelData(arm=model.arm.createData())


@dataclass(frozen=True)
class ArmConfiguration:
    """Joint values keyed by name, so code says ``cfg['arm_joint_2']`` rather than ``q[1]``."""

    names: tuple[str, ...]
    values: np.ndarray

    @classmethod
    def from_mapping(cls, model: RobotModel, mapping: dict[str, float], default: float = 0.0
                     ) -> 'ArmConfiguration':
        """The configuration of ``mapping`` (name -> value), ``default`` for the joints it does not name."""
        unknown = sorted(set(mapping) - set(model.joint_names))
        if unknown:
            raise KeyError(f'unknown arm joint(s) {unknown}; joints are {list(model.joint_names)}')
        return cls(model.joint_names, np.array([float(mapping.get(n, default)) for n in model.joint_names]))

    @classmethod
    def from_vector(cls, model: RobotModel, q) -> 'ArmConfiguration':
        """The configuration of the vector ``q`` in the model's joint order."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (model.n,):
            raise ValueError(f'expected {model.n} arm joint values, got {q.shape[0]}')
        return cls(model.joint_names, q.copy())

    def __getitem__(self, name: str) -> float:
        return float(self.values[self.names.index(name)])

    def as_dict(self) -> dict[str, float]:
        """Joint name -> value [rad]."""
        return {n: float(v) for n, v in zip(self.names, self.values)}


def rover_rotation(roll: float) -> np.ndarray:
    """R_s: orientation of S in W for a rover roll ``roll`` [rad] about the pipe axis (world x)."""
    return pin.rpy.rpyToMatrix(roll, 0.0, 0.0)


def gravity_in_rover_frame(roll: float, g: float = GRAVITY) -> np.ndarray:
    """Gravity acceleration expressed in S when the rover is rolled by ``roll`` [m/s^2]."""
    return rover_rotation(roll).T @ np.array([0.0, 0.0, -g])


def forward_kinematics(model: RobotModel, data: ModelData, q: np.ndarray) -> None:
    """Joint and frame placements for ``q`` (call before the pose/CoM accessors below)."""
    pin.forwardKinematics(model.arm, data.arm, q)
    pin.updateFramePlacements(model.arm, data.arm)


def ee_pose(model: RobotModel, data: ModelData, q: np.ndarray) -> pin.SE3:
    """T_b^s(q): probe-tip pose in S (eq. 1 evaluated by Pinocchio)."""
    forward_kinematics(model, data, q)
    return data.arm.oMf[model.ee_frame].copy()


def spatial_jacobian(model: RobotModel, data: ModelData, q: np.ndarray) -> np.ndarray:
    """J^s(q) (eq. 2): twist of B relative to S, expressed in S at S's origin, [v; w], 6 x n."""
    return pin.computeFrameJacobian(model.arm, data.arm, q, model.ee_frame, pin.WORLD)


def body_jacobian(model: RobotModel, data: ModelData, q: np.ndarray) -> np.ndarray:
    """J_b(q) = Ad_{T^-1} J^s (eq. 3): the same twist expressed in B, [v; w], 6 x n."""
    return pin.computeFrameJacobian(model.arm, data.arm, q, model.ee_frame, pin.LOCAL)


def mass_matrix(model: RobotModel, data: ModelData, q: np.ndarray) -> np.ndarray:
    """B(q) of eq. (3), symmetric n x n [kg m^2] (Pinocchio's Python crba fills both triangles)."""
    return pin.crba(model.arm, data.arm, q).copy()


def _set_gravity(model: RobotModel, data: ModelData, roll: float) -> None:
    # Gravity is the one per-step input of the arm model (the rover's roll): kept in the data workspace
    # and written into the model immediately before each Pinocchio call that reads it.
    data.gravity = gravity_in_rover_frame(roll)
    model.arm.gravity.linear = data.gravity


def nonlinear_effects(model: RobotModel, data: ModelData, q: np.ndarray, v: np.ndarray,
                      roll: float = 0.0) -> np.ndarray:
    """h(q, q') of eq. (3) without friction: Coriolis, centrifugal and gravity with the rover rolled [N m]."""
    _set_gravity(model, data, roll)
    return pin.nonLinearEffects(model.arm, data.arm, q, v)


def gravity_torques(model: RobotModel, data: ModelData, q: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """g(q): the gravity part of h, for the rover rolled by ``roll`` [N m]."""
    _set_gravity(model, data, roll)
    return pin.computeGeneralizedGravity(model.arm, data.arm, q)


def link_coms(model: RobotModel, data: ModelData, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(masses m_i, CoM positions r_i in S) of the arm's links, i = 1..n (Sec. 6, CoM_manip)."""
    forward_kinematics(model, data, q)
    masses = np.array([model.arm.inertias[i].mass for i in range(1, model.arm.njoints)])
    coms = np.array([data.arm.oMi[i].act(model.arm.inertias[i].lever) for i in range(1, model.arm.njoints)])
    return masses, coms


def arm_com(model: RobotModel, data: ModelData, q: np.ndarray) -> np.ndarray:
    """CoM_manip = sum(m_i r_i) / sum(m_i), in S [m]."""
    return np.array(pin.centerOfMass(model.arm, data.arm, q))


def arm_com_jacobian(model: RobotModel, data: ModelData, q: np.ndarray) -> np.ndarray:
    """Jacobian of the arm's CoM, d CoM_manip / dq, 3 x n, in S."""
    return np.array(pin.jacobianCenterOfMass(model.arm, data.arm, q))


def robot_com(model: RobotModel, data: ModelData, q: np.ndarray) -> np.ndarray:
    """Whole-robot CoM C_0 (rover + arm) in S [m]."""
    return (model.rover_mass * model.rover_com + model.arm_mass * arm_com(model, data, q)) / model.total_mass


def robot_com_jacobian(model: RobotModel, data: ModelData, q: np.ndarray) -> np.ndarray:
    """Jacobian of the whole-robot CoM, d C_0 / dq, 3 x n, in S (the rover's own CoM is fixed in S)."""
    return arm_com_jacobian(model, data, q) * (model.arm_mass / model.total_mass)


def reach(model: RobotModel, data: ModelData) -> float:
    """Distance from the turret axis to the probe tip with the arm straight (q = 0) [m]."""
    forward_kinematics(model, data, pin.neutral(model.arm))
    turret = data.arm.oMi[1].translation
    tip = data.arm.oMf[model.ee_frame].translation
    return float(np.linalg.norm((tip - turret)[:2]))
