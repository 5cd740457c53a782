"""plant_node's wheel command contract: torques, or the brake request (velocity 0)."""
import pytest

from piperack.nodes import conversions as cv
from piperack.nodes.plant_node import is_brake


def _parsed(**fields):
    msg = cv.joint_state_msg(0, cv.EQUIVALENT_WHEELS, **fields)
    return cv.parse_joint_state(msg, cv.EQUIVALENT_WHEELS, require=('effort',))


def test_torque_command_is_not_a_brake():
    assert not is_brake(_parsed(effort=(0.3, -0.2)))


def test_velocity_zero_is_the_brake_request():
    assert is_brake(_parsed(velocity=(0.0, 0.0), effort=(0.0, 0.0)))


def test_the_efforts_stay_required_with_the_brake_request():
    with pytest.raises(cv.Rejected, match='effort'):
        _parsed(velocity=(0.0, 0.0))     # every reader of the topic uses them
