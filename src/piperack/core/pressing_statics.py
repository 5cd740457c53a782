"""Can the wheels' friction hold the pressing force?  The statics of the inspection pose, before start.

At the inspection pose the robot stands balanced (whole-robot CoM above the support pipe's axis, theta
= 0: the MPC's setpoint) and the inspected pipe pushes back on the probe with the pressing force f
along -z of the probe.  In the sagittal plane (y, z of W), with o the support pipe's axis, the wheels
touch the pipe at p_j = o + R_p n_j (n_j the unit vector from o to wheel j's centre) with a normal
force N_j n_j and a tangential force T_j t_j, t_j = (-n_z, n_y) (T_j = tau_wj / R_w, the wheel torque
over the wheel radius).  Force and moment balance about o:

    N_1 n_1 + N_2 n_2 + T_1 t_1 + T_2 t_2 + m g + f = 0,     R_p (T_1 + T_2) + (p_tip - o) x f = 0

(the weight's moment is zero at theta = 0).  The MPC shares the wheel torque equally (its cost is
symmetric in the two wheels and its friction bound (8), docs/MPC.md, spreads the rover's weight by the
lever rule without the contact force, so it does not bind), up to the wheel limit, beyond which the
arm's F_p takes the rest (docs/STABILIZATION.md): T_1 = T_2 = T with |T| <= tau_max / R_w.  The
pressing moves load from the wheel on the inspected pipe's far side to the near one, and the wheel it
unloads must still hold |T| <= mu N_j.  This is a necessary condition (statics, no margin): a case
that breaks it slips once the pressing force reaches its largest level, whatever the controller does
with equal wheel torques.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piperack.core import geometry
from piperack.core.model import GRAVITY, ModelData, RobotModel, robot_com
from piperack.core.params import PipeParams, RoverParams


@dataclass(frozen=True)
class PressingStatics:
    """The wheels' loads at the inspection pose under the pressing force ``force`` [N]."""

    force: float
    wheel_torque: float                 # each wheel's, shared equally and within the limit [N m]
    needed_torque: float                # each wheel's share of the whole moment (before the limit) [N m]
    tangential: float                   # each wheel's tangential force T [N]
    normal: tuple[float, float]         # N_1 (wheel 1, +y of S), N_2 [N]
    mu: float

    @property
    def utilisation(self) -> tuple[float, float]:
        """|T| / (mu N_j) of each wheel (inf for a wheel that lifts off)."""
        return tuple(abs(self.tangential) / (self.mu * n) if n > 0.0 else float('inf')   # type: ignore[return-value]
                     for n in self.normal)

    @property
    def slipping_wheel(self) -> int | None:
        """1 or 2: the wheel whose friction cannot hold its share (the worse one), None if both can."""
        u = self.utilisation
        worst = int(np.argmax(u))
        return worst + 1 if u[worst] > 1.0 else None


def pressing_statics(model: RobotModel, data: ModelData, rover: RoverParams, support: PipeParams,
                     q: np.ndarray, tip: np.ndarray, probe_axis: np.ndarray, force: float, mu: float,
                     wheel_torque_limit: float) -> PressingStatics:
    """The wheels' loads with the arm at ``q`` pressing ``force`` [N].

    ``probe_axis``: the probe's z in W, (y, z) or (x, y, z); ``tip``: where it presses, in W; the rover
    balanced on ``support`` at theta = 0.  With the wheels' share beyond ``wheel_torque_limit`` the torque
    is the limit (the arm's F_p takes the rest; its own force is not added to the balance).
    """
    tip, axis = np.asarray(tip, dtype=float)[-2:], np.asarray(probe_axis, dtype=float)[-2:]
    com = robot_com(model, data, q)
    roll = geometry.roll_for_theta(rover, support, com, 0.0)
    origin = geometry.standing_pose(rover, support, roll)
    o = np.asarray(support.center, dtype=float)
    n = [(w - o) / np.linalg.norm(w - o) for w in geometry.wheel_centers(rover, origin, roll)]
    t = [np.array([-v[1], v[0]]) for v in n]
    f = -force * axis / np.linalg.norm(axis)          # the inspected pipe pushes back on the probe
    r = tip - o
    moment = r[0] * f[1] - r[1] * f[0]
    needed = -moment / (2.0 * support.radius)         # T of each wheel for the whole moment
    limit = wheel_torque_limit / rover.wheel_radius
    T = float(np.clip(needed, -limit, limit))
    weight = np.array([0.0, -model.total_mass * GRAVITY])
    normal = np.linalg.solve(np.column_stack(n), -(T * (t[0] + t[1]) + weight + f))
    return PressingStatics(force=float(force), wheel_torque=T * rover.wheel_radius,
                           needed_torque=needed * rover.wheel_radius, tangential=T,
                           normal=(float(normal[0]), float(normal[1])), mu=float(mu))
