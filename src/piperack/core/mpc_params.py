"""Parameters of the Section-6 linear MPC (eqs. 6-10): the ``mpc`` section of mpc_node's parameter file.

Horizon, weights and terminal ingredients of the QP (:mod:`piperack.core.mpc_qp`), the input bounds
(9), the friction coefficient of (7), the model form of (6) and the observers of the offset-free MPC
(:class:`piperack.core.mpc.MpcController`); docs/MPC.md lists the keys.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from piperack.core import config


@dataclass(frozen=True)
class MpcParams:
    """The ``mpc`` section of an mpc_node parameter file (SI units; docs/MPC.md lists the keys)."""

    horizon: int = 10
    sample_time: float = 0.01
    q_diag: tuple[float, float] = (0.001, 0.001)
    r_diag: tuple[float, float, float] = (0.1, 0.01, 0.01)
    sigma: float = 10.0
    delta: float = 0.05
    terminal_facets: int = 8
    mu: float = 0.85
    arm_force_limit: float = 10.0
    wheel_torque_limit: float = 1.0
    theta_limit: float = math.radians(20.0)
    use_arm_force: bool = True
    model_form: Literal['urdf', 'point_mass'] = 'urdf'
    mass_scale: float = 1.0
    slack_weight: float = 100.0
    terminal_slack_weight: float = 100.0
    eps_abs: float = 1.0e-4
    eps_rel: float = 1.0e-4
    max_iter: int = 4000
    active_tol: float = 1.0e-5
    disturbance_filter: float = 0.0
    theta_filter: float = 1.0
    target_wheel_share: float = 0.9   # fraction of the wheel limit the offset-free target may use

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if self.horizon < 1:
            raise ValueError(f'horizon: must be >= 1, got {self.horizon}')
        if self.terminal_facets < 3:
            raise ValueError(f'terminal_facets: must be >= 3, got {self.terminal_facets}')
        for name in ('sample_time', 'sigma', 'delta', 'mu', 'arm_force_limit', 'wheel_torque_limit',
                     'theta_limit', 'mass_scale', 'slack_weight', 'terminal_slack_weight', 'eps_abs'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')
        if min(self.q_diag) < 0.0 or min(self.r_diag) <= 0.0:
            raise ValueError('q_diag must be >= 0 and r_diag > 0')
        if not 0.0 <= self.disturbance_filter <= 1.0:
            raise ValueError(f'disturbance_filter: must be in [0, 1], got {self.disturbance_filter}')
        if not 0.0 < self.theta_filter <= 1.0:
            raise ValueError(f'theta_filter: must be in (0, 1], got {self.theta_filter}')
        if not 0.0 < self.target_wheel_share <= 1.0:
            raise ValueError(f'target_wheel_share: must be in (0, 1], got {self.target_wheel_share}')


def load_mpc_params(path: str | Path, node: str = 'mpc_node') -> MpcParams:
    """MpcParams from the ``mpc`` section of ``node`` (merged with ``/**``) in a ROS 2 parameter file."""
    return config.load(MpcParams, path, node, 'mpc')
