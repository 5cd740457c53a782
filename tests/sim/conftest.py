"""Shared fixtures of the plant tests: one Pinocchio model for every plant."""
from __future__ import annotations

import pytest

from piperack.core import model as rm


@pytest.fixture(scope='session')
def robot_model() -> rm.RobotModel:
    return rm.load_robot_model()
