"""plant_node's wheel command contract: torques, or the brake request (velocity 0)."""
import pytest

from piperack.nodes import conversions as cv
from piperack.nodes.plant_node import check_wheel_command, is_brake


def _parsed(**fields):
    msg = cv.joint_state_msg(0, cv.EQUIVALENT_WHEELS, **fields)
    return cv.parse_joint_state(msg, cv.EQUIVALENT_WHEELS, require=('effort',))


def test_torque_command_is_not_a_brake():
    cmd = _parsed(effort=(0.3, -0.2))
    check_wheel_command(cmd)
    assert not is_brake(cmd)


def test_velocity_zero_is_the_brake_request():
    cmd = _parsed(velocity=(0.0, 0.0), effort=(0.0, 0.0))
    check_wheel_command(cmd)
    assert is_brake(cmd)


def test_nonzero_wheel_velocity_is_rejected():
    with pytest.raises(cv.Rejected, match='velocity 0 only'):
        check_wheel_command(_parsed(velocity=(0.0, 0.5), effort=(0.0, 0.0)))
    with pytest.raises(cv.Rejected, match='effort'):
        _parsed(velocity=(0.0, 0.0))     # the efforts stay required: every reader of the topic uses them
