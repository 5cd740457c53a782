"""Reference policies for the plant without the controllers: the plant command line and benchmarks."""
from __future__ import annotations

import numpy as np

from piperack.core import model as rm
from piperack.sim.plant import Measurement, Plant, PlantCommand

# Holding gains: a PD of 15 N m/rad, 2 N m s/rad holds theta0 without slip (docs/ROBOT.md, measured plant facts).
KP, KD = 15.0, 2.0


class HoldPolicy:
    """Wheel PD on theta about theta0 with gravity feed-forward, arm gravity compensation."""

    def __init__(self, plant: Plant):
        self.model = plant.model
        self.data = rm.create_data(plant.model)
        self.theta0 = plant.params.initial_theta
        pipe, rover = plant.description.rack.support, plant.description.robot.rover
        self.ratio = pipe.radius / rover.wheel_radius
        self.mgl = plant.model.total_mass * rm.GRAVITY * 0.2

    def __call__(self, m: Measurement) -> PlantCommand:
        tr = m.truth
        u = (-self.mgl * np.sin(tr.theta) / (2 * self.ratio) - KP * (tr.theta - self.theta0)
             - KD * tr.theta_dot)
        tau = rm.gravity_torques(self.model, self.data, m.arm_position, float(m.rover_pose[2]))
        return PlantCommand(u, u, tau)
