"""The torque-box bound of the Case 1 map."""
from __future__ import annotations

import math

import numpy as np

from piperack.sweep.bound import torque_bound


def test_bound_grows_with_the_wheel_limit_and_is_symmetric():
    small, large = torque_bound(0.5), torque_bound(1.0)
    assert 0.0 < small.hold_angle_rad < large.hold_angle_rad < math.pi / 2
    th = np.linspace(-0.5, 0.5, 41)
    thd = np.linspace(-3.0, 3.0, 41)
    T, TD = np.meshgrid(th, thd)
    a, b = small.recoverable(T, TD), large.recoverable(T, TD)
    assert a.sum() < b.sum() and not (a & ~b).any()
    assert (a == small.recoverable(-T, -TD)).all()
    # At rest: recoverable exactly up to the static hold angle.
    assert small.recoverable(0.99 * small.hold_angle_rad, 0.0) and not small.recoverable(1.01 * small.hold_angle_rad, 0.0)
    # Moving inwards fast enough from beyond theta* is recoverable, slowly it is not.
    beyond = small.hold_angle_rad + 0.1
    need = float(small.min_inward_rate(np.array(beyond)))
    assert small.recoverable(beyond, -1.01 * need) and not small.recoverable(beyond, -0.99 * need)
