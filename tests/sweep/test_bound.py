"""The torque-box bound of the Case 1 map."""
from __future__ import annotations

import math

import numpy as np

from piperack.sweep.bound import torque_bound


def test_bound_grows_with_the_wheel_limit_and_is_symmetric():
    small, large = torque_bound(0.5), torque_bound(1.0)
    assert 0.0 < small.hold_angle_rad < large.hold_angle_rad < math.pi / 2
    T, TD = np.meshgrid(np.linspace(-0.5, 0.5, 41), np.linspace(-3.0, 3.0, 41))
    a, b = small.recoverable(T, TD), large.recoverable(T, TD)
    assert a.sum() < b.sum() and not (a & ~b).any()
    assert (a == small.recoverable(-T, -TD)).all()


def test_bound_is_the_braking_separatrix():
    b = torque_bound(0.5)
    star = b.hold_angle_rad
    # At rest: recoverable exactly up to the static hold angle.
    assert b.recoverable(0.99 * star, 0.0) and not b.recoverable(1.01 * star, 0.0)
    # Through the top towards +theta*: the same braking energy whichever side it starts from.
    up0 = float(b.upper_rate(0.0))
    assert b.recoverable(0.0, 0.99 * up0) and not b.recoverable(0.0, 1.01 * up0)
    assert float(b.upper_rate(-0.05)) > up0 > float(b.upper_rate(0.05)) > 0.0
    # Beyond theta*: only moving back fast enough.
    beyond = star + 0.1
    need = -float(b.upper_rate(beyond))
    assert need > 0.0 and b.recoverable(beyond, -1.01 * need) and not b.recoverable(beyond, -0.99 * need)
    # Braking with -M from the upper boundary stops at theta* (I th'' = mgL sin th - M); 2 % faster passes it.
    for scale, stops_before in ((1.0, True), (1.02, False)):
        th, thd, dt = -0.1, scale * float(b.upper_rate(-0.1)), 1e-5
        while thd > 0.0 and th < star + 0.05:
            thd += dt * (b.gravity_moment * math.sin(th) - b.moment) / b.inertia
            th += dt * thd
        assert (abs(th - star) < 5e-3) if stops_before else th > star + 0.01
