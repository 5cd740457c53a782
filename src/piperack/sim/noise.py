"""Seeded Gaussian measurement noise (docs/PLANT.md "Noise").

One generator per plant, re-seeded at every reset, drawing the same number of samples every period
whatever the sigmas, so a run with a fixed seed is reproducible and changing one sigma does not
reshuffle the noise of the other channels.  The paper's theta noise (sigma = 0.01 rad) is applied to
the measured rover roll: the controllers compute theta from the roll and the arm joints.
"""
from __future__ import annotations

import numpy as np

from piperack.sim.params import NoiseParams


class MeasurementNoise:
    """Adds noise to the rover pose/twist, joint states and probe wrench of one measurement."""

    def __init__(self, params: NoiseParams, n_joints: int):
        self.n_joints = n_joints
        self.set_sigmas(params)
        self.reset(params.seed)

    def set_sigmas(self, params: NoiseParams) -> None:
        """The standard deviations of ``params`` from the next sample on (the seed is the reset's):
        the generator's stream goes on unchanged, so a run stays reproducible."""
        params.validate()
        self.params = p = params
        n = self.n_joints
        # Per-sample sigmas in draw order: rover pose (y, z, roll), twist (y', z', roll'),
        # joint positions, joint velocities, wrench force, wrench torque.
        self._sigma = np.concatenate([
            [p.rover_position, p.rover_position, p.theta],
            [p.rover_velocity, p.rover_velocity, p.theta_dot],
            np.full(n, p.joint_position), np.full(n, p.joint_velocity),
            np.full(3, p.wrench_force), np.full(3, p.wrench_torque)])

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def sample(self) -> dict[str, np.ndarray]:
        """One period's noise, split by channel (same keys as the measurement fields it perturbs)."""
        e = self._rng.standard_normal(self._sigma.size) * self._sigma
        n = self.n_joints
        return {'rover_pose': e[0:3], 'rover_twist': e[3:6], 'joint_position': e[6:6 + n],
                'joint_velocity': e[6 + n:6 + 2 * n], 'probe_wrench': e[6 + 2 * n:12 + 2 * n]}
