"""The wheels' friction under the pressing force at the inspection pose (piperack.core.pressing_statics)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from piperack import resources
from piperack.core.model import GRAVITY, create_data, load_robot_model
from piperack.core.params import PipeParams, load_description
from piperack.core.pressing_statics import pressing_statics

DESC = load_description(resources.config_path('robot.yaml'))
MODEL = load_robot_model()
UP = np.array([0.0, 0.0, 1.0])   # the probe presses upwards on the pipe above it


def statics(lever: float, force: float = 9.0, mu: float = 0.85, limit: float = 1.0, support: PipeParams | None = None):
    support = support or DESC.rack.support
    tip = np.array([0.0, support.center[0] - lever, support.center[1]])
    return pressing_statics(MODEL, create_data(MODEL), DESC.robot.rover, support, np.zeros(MODEL.arm.nq), tip, UP,
                            force, mu, limit)


def test_the_balance_holds_and_the_pressing_unloads_the_far_wheel():
    s = statics(0.48)
    rover, support = DESC.robot.rover, DESC.rack.support
    assert s.needed_torque == pytest.approx(-9.0 * 0.48 / (2 * support.radius) * rover.wheel_radius)
    assert s.normal[0] < s.normal[1]               # wheel 1 (+y) on the far side from the inspected pipe (-y)
    free = statics(0.48, force=0.0)
    assert free.normal[0] == pytest.approx(free.normal[1], rel=0.2)   # the arm at rest: nearly even
    assert s.utilisation[0] > s.utilisation[1] and s.slipping_wheel is None


def test_far_enough_the_unloaded_wheel_slips_and_friction_frees_it():
    near, far = statics(0.48), statics(0.80)
    assert near.slipping_wheel is None and far.slipping_wheel == 1 and far.utilisation[0] > 1.0
    assert statics(0.80, mu=2.0).slipping_wheel is None
    assert statics(0.80, force=3.0).slipping_wheel is None


def test_beyond_the_wheel_limit_the_share_is_the_limit():
    s = statics(0.48, limit=0.3)
    assert abs(s.wheel_torque) == pytest.approx(0.3) and abs(s.needed_torque) > 0.3
    assert abs(s.tangential) == pytest.approx(0.3 / DESC.robot.rover.wheel_radius)


def test_a_heavier_robot_loads_both_wheels():
    heavy = dataclasses.replace(MODEL, rover_mass=MODEL.rover_mass + 10.0)
    s = pressing_statics(heavy, create_data(MODEL), DESC.robot.rover, DESC.rack.support, np.zeros(MODEL.arm.nq),
                         np.array([0.0, -1.71, 2.0276]), UP, 9.0, 0.85, 1.0)
    assert min(s.normal) > min(statics(0.48).normal) and sum(s.normal) > MODEL.total_mass * GRAVITY
