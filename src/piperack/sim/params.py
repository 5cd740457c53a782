"""Typed plant configuration: the ``plant`` section of ``config/plant.yaml`` (node ``plant_node``).

Units: Hz, s, N m, rad, m, N.  The controllers' model error (the paper's +50 % robot mass) is NOT a
plant parameter: the plant always simulates the URDF; the error belongs to the controllers' own
configuration (``controller_mass_scale`` there), see docs/PLANT.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from piperack.core import config
from piperack.core.model import CASE1_THETA0, REST_CONFIGURATION, RobotModel

PLANT_NODE = 'plant_node'
PLANT_SECTION = 'plant'


@dataclass(frozen=True)
class NoiseParams:
    """Gaussian measurement noise (standard deviations), drawn from one seeded generator.

    ``theta`` is applied to the measured rover roll: the controllers compute theta from the roll and
    the arm joints, so it reaches their theta one-to-one (paper: sigma = 0.01 rad).
    """

    seed: int = 0
    theta: float = 0.01            # rover roll [rad]
    theta_dot: float = 0.0         # rover roll rate [rad/s]
    rover_position: float = 0.0    # rover y, z [m]
    rover_velocity: float = 0.0    # rover y-dot, z-dot [m/s]
    joint_position: float = 0.0    # arm and wheel joint positions [rad]
    joint_velocity: float = 0.0    # arm and wheel joint velocities [rad/s]
    wrench_force: float = 0.0      # probe force components [N]
    wrench_torque: float = 0.0     # probe torque components [N m]

    def validate(self) -> None:
        for name in ('theta', 'theta_dot', 'rover_position', 'rover_velocity', 'joint_position',
                     'joint_velocity', 'wrench_force', 'wrench_torque'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'noise.{name}: must be >= 0, got {getattr(self, name)}')


@dataclass(frozen=True)
class FallParams:
    """Episode-end criteria (any one ends the run with its reason)."""

    theta_limit: float = 0.5236        # |theta| beyond this [rad] (30 deg: above the MPC's 20 deg bound)
    wheel_off_time: float = 0.05       # an equivalent wheel without pipe contact this long [s]
    body_contact: bool = True          # rover body or bogies touching any pipe

    def validate(self) -> None:
        if not 0.0 < self.theta_limit < math.pi:
            raise ValueError(f'fall.theta_limit: must be in (0, pi), got {self.theta_limit}')
        if self.wheel_off_time < 0.0:
            raise ValueError(f'fall.wheel_off_time: must be >= 0, got {self.wheel_off_time}')


@dataclass(frozen=True)
class PlantParams:
    """Physics, actuation, scenario and episode-end settings of the PyBullet plant."""

    physics_rate: float = 1000.0           # physics steps per second [Hz]
    control_period: float = 0.01           # zero-order-hold period of the commands [s]
    solver_iterations: int = 50
    mu: float = 0.85                       # wheel-pipe Coulomb friction (pipe 1.0 x wheel mu)
    arm_mu: float = 0.3                    # arm/probe-pipe Coulomb friction
    joint_friction: float = 0.05           # Coulomb friction of every arm joint [N m]
    wheel_torque_limit: float = 1.0        # per equivalent wheel, eq. (9) [N m]
    arm_torque_limit: float = 10.0         # per arm joint [N m]
    initial_theta: float = CASE1_THETA0    # CoM angle about the support pipe at reset [rad]
    initial_theta_dot: float = 0.0         # its rate at reset, rolling on the pipe without slip [rad/s]
    initial_arm_configuration: tuple[float, ...] = REST_CONFIGURATION
    hold_rover: bool = False               # lock rover joints and wheels (arm-only experiments)
    gui: bool = False
    noise: NoiseParams = field(default_factory=NoiseParams)
    fall: FallParams = field(default_factory=FallParams)

    def validate(self) -> None:
        if self.physics_rate <= 0.0 or self.control_period <= 0.0:
            raise ValueError('physics_rate and control_period must be > 0')
        if abs(self.substeps - self.control_period * self.physics_rate) > 1e-6:
            raise ValueError(f'control_period ({self.control_period} s) must be a whole number of physics '
                             f'steps (1/{self.physics_rate} s)')
        if self.solver_iterations < 1:
            raise ValueError(f'solver_iterations: must be >= 1, got {self.solver_iterations}')
        for name in ('mu', 'arm_mu', 'joint_friction', 'wheel_torque_limit', 'arm_torque_limit'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name}: must be >= 0, got {getattr(self, name)}')

    @property
    def time_step(self) -> float:
        """Physics step [s]."""
        return 1.0 / self.physics_rate

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return max(1, round(self.control_period * self.physics_rate))


def load_plant_params(path: str | Path, node: str = PLANT_NODE, overrides: dict | None = None) -> PlantParams:
    """PlantParams from the ``plant`` section of ``node`` (merged with ``/**``) in a parameter file."""
    return config.load(PlantParams, path, node, PLANT_SECTION, overrides)


LIMIT_MARGIN = 1.0e-3   # initial arm joints kept this far inside their limits [rad]


def initial_arm_position(params: PlantParams, model: RobotModel) -> np.ndarray:
    """The arm joints [rad] the plant starts with: ``initial_arm_configuration`` kept LIMIT_MARGIN inside
    the URDF limits (PyBullet's limit constraint kicks a joint that starts outside or on its limit: the
    paper's rest configuration has joint 3 at -1.048558, beyond the +-1.047 module limit)."""
    return np.clip(np.asarray(params.initial_arm_configuration, dtype=float),
                   model.lower + LIMIT_MARGIN, model.upper - LIMIT_MARGIN)
