"""The PyBullet plant: lockstep stepping of the rover on its pipe with the arm (docs/PLANT.md).

``Plant.step(command)`` holds the command for one control period (zero-order hold over
``PlantParams.substeps`` physics steps, the torques re-applied before every ``stepSimulation``, since a
PyBullet TORQUE_CONTROL command lasts one step) and returns the new :class:`Measurement`.  Commands are
clipped to the torque limits and the clipping is reported.  Free of ROS; deterministic for a seed.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pybullet as p

from piperack import resources
from piperack.core import geometry
from piperack.core.model import RobotModel, create_data, load_robot_model, robot_com
from piperack.core.params import Description, load_description
from piperack.sim import sensors
from piperack.sim import world as sim_world
from piperack.sim.noise import MeasurementNoise
from piperack.sim.params import NoiseParams, PlantParams, initial_arm_position
from piperack.sim.sensors import ContactPoint, WheelTruth

# Episode-end reasons (Measurement.reason; '' while running).
THETA_LIMIT = 'theta_limit'
WHEEL_OFF = ('wheel_1_off', 'wheel_2_off')
BODY_CONTACT = 'rover_body_contact'


@dataclass(frozen=True)
class PlantCommand:
    """Equivalent wheel torques (tau_w1: +y side, tau_w2: -y side) and arm joint torques [N m]."""

    tau_w1: float
    tau_w2: float
    tau_arm: np.ndarray

    @classmethod
    def zero(cls, n_arm: int) -> 'PlantCommand':
        return cls(0.0, 0.0, np.zeros(n_arm))


@dataclass(frozen=True)
class Truth:
    """Noise-free state for metrics (W frame; sagittal rover coordinates)."""

    theta: float                          # whole-robot CoM angle about the support pipe [rad]
    theta_dot: float                      # [rad/s]
    com: np.ndarray                       # whole-robot CoM in W [m]
    rover_pose: np.ndarray                # y, z [m], roll [rad] of S in W
    rover_twist: np.ndarray               # y', z' [m/s], roll' [rad/s]
    wheels: tuple[WheelTruth, WheelTruth]  # equivalent wheel 1 (+y), 2 (-y)
    arm_contacts: tuple[ContactPoint, ...]   # every arm-pipe contact (probe included)
    body_contacts: tuple[ContactPoint, ...]  # rover body/bogie-pipe contacts
    ee_position: np.ndarray               # probe tip in W [m]
    ee_rotation: np.ndarray               # probe tip orientation in W
    probe_wrench: np.ndarray              # noise-free [f; tau] on the probe in B


@dataclass(frozen=True)
class Measurement:
    """What the plant publishes after a control period (noisy channels marked)."""

    t: float                              # sim time [s]
    arm_position: np.ndarray              # noisy [rad]
    arm_velocity: np.ndarray              # noisy [rad/s]
    arm_effort: np.ndarray                # applied (clipped) joint torque [N m]
    wheel_position: np.ndarray            # 4 wheels, noisy [rad]
    wheel_velocity: np.ndarray            # noisy [rad/s]
    wheel_effort: np.ndarray              # applied torque per wheel (half its side's) [N m]
    rover_pose: np.ndarray                # y, z, roll: noisy (theta noise on the roll)
    rover_twist: np.ndarray               # y', z', roll': noisy
    probe_wrench: np.ndarray              # [f; tau] the pipe exerts on the probe, in B: noisy
    probe_contact: bool
    tau_w_applied: np.ndarray             # (tau_w1, tau_w2) after clipping [N m]
    wheel_clipped: np.ndarray             # bool (2,)
    arm_clipped: np.ndarray               # bool (n,)
    truth: Truth
    reason: str                           # '' while running, else why the episode ended

    @property
    def done(self) -> bool:
        return bool(self.reason)

    def truth_fields(self) -> dict[str, float]:
        """The plant's part of the ``/plant/truth`` labelled array (docs/INTERFACES.md)."""
        tr = self.truth
        w1, w2 = tr.wheels
        planned = (sim_world.PROBE_LINK, sim_world.INSPECTED_PIPE)
        unplanned = sum((c.link, c.pipe) != planned for c in tr.arm_contacts)
        return {
            't': self.t, 'theta': tr.theta, 'theta_dot': tr.theta_dot, 'roll': float(tr.rover_pose[2]),
            'wheel_1_normal_N': w1.normal_force, 'wheel_2_normal_N': w2.normal_force,
            'wheel_1_slip_mps': w1.slip, 'wheel_2_slip_mps': w2.slip,
            'wheel_1_contact': float(w1.in_contact), 'wheel_2_contact': float(w2.in_contact),
            'tau_w1_applied': float(self.tau_w_applied[0]), 'tau_w2_applied': float(self.tau_w_applied[1]),
            'probe_force_z_N': float(tr.probe_wrench[2]), 'probe_contact': float(self.probe_contact),
            'ee_x': float(tr.ee_position[0]), 'ee_y': float(tr.ee_position[1]),
            'ee_z': float(tr.ee_position[2]),
            'unplanned_contacts': float(unplanned),
            'fell': float(self.done),
        }


def rolling_rates(radial: np.ndarray, theta_dot: float, pipe_to_wheel_ratio: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Rover (y', z' [m/s], roll' [rad/s]) and wheel joint rates [rad/s] of the rover rolling about the
    support pipe without slip at ``theta_dot``, its origin at ``radial`` (y, z) [m] from the pipe axis.

    With the arm at rest the CoM is fixed in S, so theta' = roll'.  The contact point is at rest: the
    wheel turns at theta' (R_p + R_w) / R_w in the world, theta' R_p / R_w relative to the rover."""
    rover_rate = np.array([-radial[1] * theta_dot, radial[0] * theta_dot, theta_dot])
    return rover_rate, np.full(4, pipe_to_wheel_ratio * theta_dot)


class Plant:
    """The lockstep plant.  ``reset()`` rebuilds the world, so episodes are reproducible bit for bit."""

    def __init__(self, params: PlantParams = PlantParams(), description: Description | None = None,
                 model: RobotModel | None = None, world: resources.WorldFiles | None = None):
        """The plant of ``world`` (default: the package's config/robot.yaml and urdf/); ``description`` and
        ``model``, when given, must be that world's (they save loading it again)."""
        self.params = params
        self.files = world or resources.world_files()
        self.description = description or load_description(self.files.description)
        self.model = model or load_robot_model(self.files.robot_urdf)
        n = self.model.n
        if len(params.initial_arm_configuration) != n:
            raise ValueError(f'initial_arm_configuration has {len(params.initial_arm_configuration)} values, '
                             f'the arm has {n} joints')
        self._arm_limit = np.minimum(params.arm_torque_limit, self.model.effort_limit)
        self._forces = np.zeros(4 + n)
        self._noise = MeasurementNoise(params.noise, 4 + n)
        self._support = np.asarray(self.description.rack.support.center, dtype=float)
        self.world: sim_world.World | None = None
        self.reset()

    # -- episode -----------------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> Measurement:
        """Rebuild the world, stand the rover at ``initial_theta`` with the initial arm configuration."""
        prm = self.params
        self.world = sim_world.build_world(prm, None if self.world is None else self.world.client,
                                           self.files.robot_urdf, self.files.rack_urdf)
        self._actuated = list(self.world.wheel_joints + self.world.arm_joints)
        self._contacts = sensors.ContactSensor(self.world)
        self._com = sensors.CenterOfMass(self.model, self.world)
        q_arm = initial_arm_position(prm, self.model)
        rover, pipe = self.description.robot.rover, self.description.rack.support
        com_s = robot_com(self.model, create_data(self.model), q_arm)
        roll = geometry.roll_for_theta(rover, pipe, com_s, prm.initial_theta)
        origin = geometry.standing_pose(rover, pipe, roll)
        # Start at PyBullet's resting contact penetration: from exact touching the first step free-falls
        # and the second one catches the rover with a double-weight impulse.
        radial = origin - self._support
        y, z = origin - sim_world.RESTING_PENETRATION * radial / np.linalg.norm(radial)
        rover_rate, wheel_rate = rolling_rates(np.array([y, z]) - self._support, prm.initial_theta_dot,
                                               pipe.radius / rover.wheel_radius)
        sim_world.place(self.world, np.array([y, z, roll]), np.zeros(4), q_arm, rover_rate, wheel_rate)
        self._noise.reset(prm.noise.seed if seed is None else seed)
        self.t = 0.0
        self._steps = 0
        self._off_time = np.zeros(2)
        self._reason = ''
        self._applied = (np.zeros(2), np.zeros(2, bool), np.zeros(self.model.n), np.zeros(self.model.n, bool))
        self._last = self._measure()
        return self._last

    @property
    def done(self) -> bool:
        return bool(self._reason)

    @property
    def reason(self) -> str:
        return self._reason

    def close(self) -> None:
        if self.world is not None:
            sim_world.disconnect(self.world)
            self.world = None

    def __enter__(self) -> 'Plant':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def full_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free (q, v) of Pinocchio's whole-robot model ``model.full`` (wheels as cos/sin)."""
        q, v = self._com.to_pinocchio(sensors.read_joints(self.world))
        return q.copy(), v.copy()

    def set_noise(self, noise: NoiseParams) -> None:
        """New measurement noise levels from the next measurement on (the live noise parameters; the
        generator's stream goes on, so a run with a change stays reproducible)."""
        self._noise.set_sigmas(noise)
        self.params = dataclasses.replace(self.params, noise=noise)

    # -- stepping ----------------------------------------------------------------------------------
    def measure(self) -> Measurement:
        """The measurement of the current state (the one the last step/reset returned)."""
        return self._last

    def step(self, command: PlantCommand) -> Measurement:
        """Apply ``command`` (clipped) for one control period, advance, return the new measurement."""
        prm = self.params
        tau_w = np.array([command.tau_w1, command.tau_w2], dtype=float)
        tau_w_c = np.clip(tau_w, -prm.wheel_torque_limit, prm.wheel_torque_limit)
        tau_arm = np.asarray(command.tau_arm, dtype=float)
        if tau_arm.shape != (self.model.n,):
            raise ValueError(f'expected {self.model.n} arm torques, got shape {tau_arm.shape}')
        tau_arm_c = np.clip(tau_arm, -self._arm_limit, self._arm_limit)
        self._applied = (tau_w_c, tau_w_c != tau_w, tau_arm_c, tau_arm_c != tau_arm)
        f = self._forces
        f[0:2] = 0.5 * tau_w_c[0]
        f[2:4] = 0.5 * tau_w_c[1]
        f[4:] = tau_arm_c
        w = self.world
        forces = f.tolist()
        for _ in range(prm.substeps):
            p.setJointMotorControlArray(w.robot, self._actuated, p.TORQUE_CONTROL, forces=forces,
                                        physicsClientId=w.client)
            p.stepSimulation(physicsClientId=w.client)
        self._steps += prm.substeps
        self.t = self._steps * prm.time_step
        self._last = self._measure()
        return self._last

    # -- sensing -----------------------------------------------------------------------------------
    def _measure(self) -> Measurement:
        w = self.world
        js = sensors.read_joints(w)
        com, vcom = self._com(js)
        theta, theta_dot = sensors.theta_from_com(com, vcom, self._support)
        contacts = self._contacts.read()
        tip_p, tip_R = sensors.link_pose(w, w.probe_tip_link)
        wrench = sensors.probe_wrench(contacts.probe, tip_p, tip_R)
        truth = Truth(theta=theta, theta_dot=theta_dot, com=com, rover_pose=js.position[0:3].copy(),
                      rover_twist=js.velocity[0:3].copy(), wheels=contacts.wheels, arm_contacts=contacts.arm,
                      body_contacts=contacts.rover_body, ee_position=tip_p, ee_rotation=tip_R,
                      probe_wrench=wrench)
        self._update_episode(truth)
        e = self._noise.sample()
        qj = js.position[3:] + e['joint_position']
        vj = js.velocity[3:] + e['joint_velocity']
        tau_w, wheel_clipped, tau_arm, arm_clipped = self._applied
        return Measurement(
            t=self.t, arm_position=qj[4:], arm_velocity=vj[4:], arm_effort=tau_arm.copy(),
            wheel_position=qj[:4], wheel_velocity=vj[:4], wheel_effort=np.repeat(0.5 * tau_w, 2),
            rover_pose=truth.rover_pose + e['rover_pose'], rover_twist=truth.rover_twist + e['rover_twist'],
            probe_wrench=wrench + e['probe_wrench'],
            probe_contact=any(c.normal_force > 0.0 for c in contacts.probe),
            tau_w_applied=tau_w.copy(), wheel_clipped=wheel_clipped.copy(), arm_clipped=arm_clipped.copy(),
            truth=truth, reason=self._reason)

    def _update_episode(self, truth: Truth) -> None:
        """Latch the first fall criterion met (wheel contact is checked once per control period)."""
        fall = self.params.fall
        period = self.params.control_period if self._steps else 0.0
        for k, wheel in enumerate(truth.wheels):
            self._off_time[k] = 0.0 if wheel.in_contact else self._off_time[k] + period
        if self._reason or self.params.hold_rover:
            return
        if abs(truth.theta) > fall.theta_limit:
            self._reason = THETA_LIMIT
        elif fall.body_contact and truth.body_contacts:
            self._reason = BODY_CONTACT
        else:
            off = [WHEEL_OFF[k] for k in range(2) if self._off_time[k] > fall.wheel_off_time]
            if off:
                self._reason = off[0]
