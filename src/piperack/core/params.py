"""Physical description of the robot and the pipe rack (numbers and their sources: docs/ROBOT.md), as typed dataclasses.

Frames (see docs/CONVENTIONS.md): world W has the pipes along +x and gravity along -z; the sagittal plane
is world y-z.  S is the rover body frame (the arm base).  All lengths in metres, masses in kg,
inertias in kg m^2 about the part's own CoM, angles in radians, torques in N m.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from piperack.core import config

Vec3 = tuple[float, float, float]
Vec2 = tuple[float, float]


@dataclass(frozen=True)
class RoverParams:
    """Rover (wheeled base) parts, positions in S."""

    body_mass: float = 2.8
    body_inertia: float = 0.108
    body_size: Vec3 = (0.26, 0.16, 0.05)
    bogie_mass: float = 1.2
    bogie_inertia: float = 0.002
    bogie_x: tuple[float, float] = (-0.06, 0.06)
    bogie_z: float = -0.07
    plate_mass: float = 0.01
    plate_inertia: float = 1.0e-5
    wheel_mass: float = 1.35
    wheel_inertia: float = 0.0008
    wheel_radius: float = 0.035
    wheel_width: float = 0.02
    wheel_x: tuple[float, float] = (-0.084, 0.1322)
    wheel_y: float = 0.0878
    wheel_z: float = -0.1134
    wheel_torque_limit: float = 1.0
    wheel_velocity_limit: float = 100.0

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        for name in ('body_mass', 'bogie_mass', 'wheel_mass', 'wheel_radius', 'wheel_width',
                     'wheel_y', 'wheel_torque_limit'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')


@dataclass(frozen=True)
class ArmParams:
    """Snake-like arm: turret (yaw), bending-plane tilt, a planar chain of modules, the probe wrist.

    Offsets are in the parent joint's frame at home (all joint frames aligned with S at q = 0); the
    chain extends along -x of S at home.
    """

    turret_position: Vec3 = (-0.0101, 0.0077, 0.155)
    first_module_offset: Vec3 = (-0.180, 0.0, 0.0224)
    n_modules: int = 18
    module_pitch: float = 0.0525
    probe_offset: Vec3 = (-0.033, 0.0, 0.024)
    probe_length: float = 0.02
    probe_radius: float = 0.008
    turret_mass: float = 0.0518
    tilt_mass: float = 0.2540
    module_mass: float = 0.02
    probe_mass: float = 0.02
    module_inertia: float = 6.0e-4
    turret_inertia: float = 2.0e-5
    tilt_inertia: float = 2.0e-4
    probe_inertia: float = 1.0e-6
    module_size: float = 0.055
    turret_limit: float = 3.141592653589793
    tilt_limit: float = 1.5707963267948966
    module_limit: float = 1.05
    wrist_limit: float = 1.396
    effort_limit: float = 10.0
    velocity_limit: float = 1.57
    joint_friction: float = 0.05

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if self.n_modules < 1:
            raise ValueError(f'n_modules: must be >= 1, got {self.n_modules}')
        for name in ('module_pitch', 'module_mass', 'probe_length', 'effort_limit', 'velocity_limit',
                     'module_size'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')

    @property
    def n_joints(self) -> int:
        """Turret + tilt + modules + wrist (21 for the paper's arm)."""
        return self.n_modules + 3


@dataclass(frozen=True)
class RobotParams:
    """The robot of ``robot.yaml``: the rover and the arm."""

    rover: RoverParams = RoverParams()
    arm: ArmParams = ArmParams()


@dataclass(frozen=True)
class PipeParams:
    """A horizontal pipe along world x; centre (y, z) in W."""

    center: Vec2
    radius: float = 0.1368
    length: float = 3.5

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if self.radius <= 0.0 or self.length <= 0.0:
            raise ValueError(f'pipe radius and length must be > 0, got {self.radius}, {self.length}')


@dataclass(frozen=True)
class RackParams:
    """The pipe rack: the rover sits on ``support`` and inspects ``inspected`` from below."""

    support: PipeParams = PipeParams(center=(-1.23, 2.0276))
    inspected: PipeParams = PipeParams(center=(-1.71, 2.0276))


@dataclass(frozen=True)
class Description:
    """Robot and rack, as read from ``config/robot.yaml`` (node ``/**``)."""

    robot: RobotParams = RobotParams()
    rack: RackParams = RackParams()


def load_description(path: str | Path) -> Description:
    """Load the robot and rack description from a ROS 2 parameter file (shared ``/**`` block)."""
    params = config.node_parameters(path, config.SHARED_NODE)
    subset: dict[str, Any] = {k: params[k] for k in ('robot', 'rack') if k in params}
    return config.build(Description, subset, f'{path}: ')
