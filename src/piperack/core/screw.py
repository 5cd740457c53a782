"""Screw-theory kinematics of Section 4: product of exponentials (eq. 1), spatial Jacobian (eq. 2).

The iterative spatial Jacobian, with Pinocchio's exp6 and adjoint (no hand-written matrix exponentials).

Screw axes are read from the model at q = 0: s_i is the i-th column of the spatial Jacobian at home,
[v; w] = [-w x b; w] in S (Pinocchio's [linear; angular] order).  This is an independent route to the
arm kinematics, tested against Pinocchio's own forward kinematics and Jacobians.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from piperack.core.model import RobotModel


@dataclass(frozen=True)
class ScrewChain:
    """Screw axes s_i (n x 6, in S at q = 0) and the home pose M of the probe tip in S."""

    screws: np.ndarray
    home: pin.SE3


def screw_chain(model: RobotModel) -> ScrewChain:
    """Read s_1..s_n and M from the Pinocchio model at q = 0."""
    data = model.arm.createData()
    q0 = pin.neutral(model.arm)
    jac = pin.computeJointJacobians(model.arm, data, q0)
    pin.updateFramePlacements(model.arm, data)
    return ScrewChain(screws=np.array(jac.T), home=data.oMf[model.ee_frame].copy())


def _exponentials(chain: ScrewChain, q: np.ndarray) -> list[pin.SE3]:
    """Cumulative products e^[s1]q1 ... e^[si]qi for i = 0..n (element 0 is the identity)."""
    acc = [pin.SE3.Identity()]
    for s, qi in zip(chain.screws, q):
        acc.append(acc[-1] * pin.exp6(pin.Motion(s * qi)))
    return acc


def product_of_exponentials(chain: ScrewChain, q: np.ndarray) -> pin.SE3:
    """Eq. (1): T_b^s(q) = e^[s1]q1 e^[s2]q2 ... e^[sn]qn M."""
    return _exponentials(chain, q)[-1] * chain.home


def spatial_jacobian_poe(chain: ScrewChain, q: np.ndarray) -> np.ndarray:
    """Eq. (2): J^s_i = Ad_{e^[s1]q1 ... e^[s_{i-1}]q_{i-1}} s_i, 6 x n in S, [v; w]."""
    acc = _exponentials(chain, q)
    return np.column_stack([acc[i].action @ s for i, s in enumerate(chain.screws)])


def body_jacobian_poe(chain: ScrewChain, q: np.ndarray) -> np.ndarray:
    """J_b = Ad_{T_b^s(q)^-1} J^s (Sec. 4, below eq. 3), 6 x n in B, [v; w]."""
    return product_of_exponentials(chain, q).inverse().action @ spatial_jacobian_poe(chain, q)
