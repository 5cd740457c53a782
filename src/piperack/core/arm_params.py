"""Parameters of the arm controller node's sections (Section 7, eqs. (11)-(17), and its whole-arm reference).

The hybrid controller's gains, its rover-stabilising task's (priority 2) and the sequential IK's of the
whole-arm reference (docs/ARM_REFERENCE.md), apart from the algorithms (:mod:`piperack.core.hybrid_control`,
:mod:`piperack.core.stabilization_task`, :mod:`piperack.core.arm_reference`): a scenario's sections are
checked without importing what those compute with (OSQP, SciPy), as :mod:`piperack.core.mpc_params` is
for the MPC.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from piperack.core import config
from piperack.core.avoidance import AvoidanceParams

# The largest lam * Ts at which the barrier, its acceleration held over a control period Ts, still approaches
# d_safe without alternating about it: 2 - sqrt(2) (piperack.core.clearance_barrier, "In discrete time").
MONOTONE_BARRIER_STEP = 2.0 - 2.0 ** 0.5


@dataclass(frozen=True)
class BarrierParams:
    """The clearance barrier that makes d0 a constraint on the approach (on by default).

    :mod:`piperack.core.clearance_barrier`; docs/HYBRID_CONTROL.md, "The d0 guarantee".  ``rate`` 58 1/s is
    just within ``MONOTONE_BARRIER_STEP / period`` at the 10 ms period: the latest braking the discrete
    barrier allows without alternating.  At that rate the barrier never binds on the paper's rack and
    start, whose run stays the committed one bit for bit.
    """

    enabled: bool = True
    margin: float = 0.001          # the barrier's distance is d0 + margin (the dropped terms' margin) [m]
    rate: float = 58.0             # lam [1/s]: how fast a clearance may close on d0 + margin
    watch_distance: float = 0.05   # link-pipe clearances below this are constrained [m]

    def validate(self) -> None:
        """Raise ValueError naming the first setting out of its range."""
        for name in ('margin', 'rate', 'watch_distance'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')


@dataclass(frozen=True)
class StabilizationParams:
    """Gains of the priority-2 task: k_r [1/s] (requested moment -> rate of the static moment), k_d [1/s]."""

    enabled: bool = True
    k_r: float = 1.0
    k_d: float = 4.0
    max_acceleration: float = 20.0   # |sigma''_des| clamp [N m / s^2]
    singular_threshold: float = 1e-3
    max_damping: float = 1e-6
    contact_assist: bool = False     # in contact, realise the MPC's moment through the pressing force
    contact_min_force: float = 1.0   # the assisted pressing force never drops below this [N]
    contact_max_change: float = 4.0  # |f_cmd - f_des| bound of the assist [N]
    min_lever: float = 0.05          # below this lever arm the assist is off [m]

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        for name in ('k_r', 'k_d', 'max_acceleration', 'singular_threshold', 'max_damping', 'contact_min_force',
                     'contact_max_change', 'min_lever'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name}: must be >= 0, got {getattr(self, name)}')


@dataclass(frozen=True)
class ArmReferenceParams:
    """Weights, limits and tolerances of the sequential IK (docs/ARM_REFERENCE.md)."""

    period: float = 0.01                 # Ts, the control period [s]
    rotation_weight: float = 0.5         # rho [m]: 1 rad of orientation error weighs as rho metres
    velocity_weight: float = 1.0e-4      # w_v: minimum joint speed [m^2/rad^2]
    smoothness_weight: float = 1.0e-3    # w_s: change of q' between ticks [m^2/rad^2]
    velocity_limit: float = 1.57         # v_max [rad/s]; 0 = the URDF limits
    acceleration_limit: float = 10.0     # a_max: |q'_k - q'_(k-1)| <= a_max Ts, braking before limits [rad/s^2]
    limit_margin: float = 0.0            # kept inside the joint position limits [rad]
    safe_distance: float = 0.035         # d_safe: target clearance of every pair [m] (d0 + 0.005)
    activation_distance: float = 0.20    # clearance rows bounded below this distance [m]
    max_rows: int = 48                   # at most this many (the nearest) clearance rows per tick
    limit_band: float = 0.15             # joint-limit avoidance acts in this fraction of each half-range
    limit_weight: float = 1.0e-2         # w_l [m^2/rad^2]
    limit_speed: float = 0.3             # inward joint speed it asks for at the limit [rad/s]
    rover_settle_s: float = 3.0          # balanced rover: theta_0 -> 0 in this time (build_for_rover) [s]
    # Contact stage after the plan: the probe onto the inspected pipe in this time; 0 = none [s].
    contact_s: float = 0.0
    contact_safe_distance: float = 0.032  # d_safe of the link - inspected pipe rows in the contact stage [m]
    tolerance: float = 1.0e-5            # OSQP eps_abs = eps_rel (constraints in m, scaled by Ts)
    position_tolerance: float = 0.01     # largest allowed |p_ref - p_plan| on the way [m]
    orientation_tolerance: float = 0.03  # largest allowed angle of R_plan^T R_ref on the way [rad]

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        for name in ('period', 'rotation_weight', 'position_tolerance', 'orientation_tolerance',
                     'acceleration_limit', 'rover_settle_s'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')
        if self.max_rows < 1 or not 0.0 < self.limit_band <= 1.0:
            raise ValueError(f'need max_rows >= 1 and 0 < limit_band <= 1, got {self.max_rows}, {self.limit_band}')
        for name in ('velocity_weight', 'smoothness_weight', 'velocity_limit', 'limit_margin', 'limit_weight',
                     'limit_speed', 'tolerance', 'contact_s'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name}: must be >= 0, got {getattr(self, name)}')
        if not 0.0 < self.safe_distance < self.activation_distance:
            raise ValueError(f'need 0 < safe_distance < activation_distance, got {self.safe_distance}, '
                             f'{self.activation_distance}')
        if self.contact_s > 0.0 and not 0.0 < self.contact_safe_distance <= self.safe_distance:
            raise ValueError(f'need 0 < contact_safe_distance <= safe_distance, got {self.contact_safe_distance}, '
                             f'{self.safe_distance}')


CONFIG_SECTION = 'arm_controller'
CONFIG_NODE = 'arm_controller_node'


@dataclass(frozen=True)
class HybridParams:
    """Gains and thresholds of Section 7 (paper values by default: Sec. 8; sources in docs/ROBOT.md)."""

    period: float = 0.01                 # control period Ts [s] (integrates the force error)
    k_p: float = 270.0                   # K_P = k_p I6 [1/s^2]
    k_d: float = 35.0                    # K_D = k_d I6 [1/s]
    k_pf: float = 1.0                    # K_Pf [1/kg]: force error -> acceleration through Lambda
    k_if: float = 3.0                    # K_If [1/(kg s)]
    lambda_d_contact: float = 0.0        # lambda = 1 at or below this tip-surface distance [m]
    lambda_d_free: float = 0.02          # lambda = 0 at or beyond this distance [m]
    lambda_filter: float = 1.0           # lambda <- lambda + c (lambda_step - lambda); 1 = no filter
    contact_force_on: float = 0.0        # > 0: pressing force that latches contact (lambda = 1) [N]
    contact_force_off: float = 0.0       # the latch releases at or below this pressing force [N]
    roll_filter: float = 1.0             # gain c of the complementary roll filter per step; 1 = raw roll
    singular_threshold: float = 0.05     # eps on the singular values of J B^-1/2
    max_damping: float = 1.0e-3          # mu_max^2
    null_damping: float = 20.0           # K_Dq: joint damping of the self-motion at priority 3 [1/s]
    posture_k_p: float = 100.0           # K_Pq toward the whole-arm reference q_ref [1/s^2]
    posture_avoidance_start: float = 0.035  # d_start of eq. (16) while a posture reference is set [m]
    moment_k_p: float = 100.0            # K_Ps: rover task around sigma(q_ref), stiffness [1/s^2]
    moment_k_d: float = 20.0             # K_Ds: and damping [1/s]
    friction_compensation: float = 0.0   # Coulomb joint friction fed forward along q'_ref [N m]
    friction_velocity: float = 0.01      # its tanh smoothing speed [rad/s]
    max_avoidance_acceleration: float = 100.0  # |B^-1 tau_av| clamp, per joint [rad/s^2]
    torque_limit: float = 0.0            # > 0 overrides the URDF effort limits [N m]
    avoidance: AvoidanceParams = field(default_factory=AvoidanceParams)
    stabilization: StabilizationParams = field(default_factory=StabilizationParams)
    barrier: BarrierParams = field(default_factory=BarrierParams)

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        for name in ('period', 'k_p', 'k_d'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')
        for name in ('k_pf', 'k_if', 'singular_threshold', 'max_damping', 'null_damping', 'torque_limit',
                     'max_avoidance_acceleration', 'posture_k_p', 'moment_k_p',
                     'moment_k_d', 'friction_compensation'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name}: must be >= 0, got {getattr(self, name)}')
        if not self.lambda_d_free > self.lambda_d_contact:
            raise ValueError(f'lambda_d_free ({self.lambda_d_free}) must exceed lambda_d_contact '
                             f'({self.lambda_d_contact})')
        if self.barrier.rate * self.period > MONOTONE_BARRIER_STEP:
            raise ValueError(f'barrier.rate: at most {MONOTONE_BARRIER_STEP / self.period:.1f} 1/s at the period of '
                             f'{self.period} s (rate x period <= 2 - sqrt(2): beyond it the barrier, its acceleration '
                             f'held for a period, alternates about d0 + margin), got {self.barrier.rate}')
        if self.friction_velocity <= 0.0:
            raise ValueError(f'friction_velocity: must be > 0, got {self.friction_velocity}')
        for name in ('lambda_filter', 'roll_filter'):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f'{name}: must be in (0, 1], got {getattr(self, name)}')
        if min(self.contact_force_on, self.contact_force_off) < 0.0 or (
                self.contact_force_on > 0.0 and self.contact_force_off >= self.contact_force_on):
            raise ValueError(f'need contact_force_on >= 0 and 0 <= contact_force_off < contact_force_on, got '
                             f'{self.contact_force_on}, {self.contact_force_off}')


def load_hybrid_params(path: str | Path, node: str = CONFIG_NODE) -> HybridParams:
    """HybridParams from the ``arm_controller`` section of a ROS 2 parameter file."""
    return config.load(HybridParams, path, node, CONFIG_SECTION)
