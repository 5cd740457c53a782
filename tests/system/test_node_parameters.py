"""The nodes' parameters through rclpy's own API: descriptors, refused sets, accepted ones queued.

Real nodes (plant, MPC, arm controller) built in this process from the Case-2 scenario, as their
process builds them; the sets go through ``set_parameters_atomically``, which the parameter services
call.  Over the services, on running Case 1 and Case 2: tests/system/test_live_parameter_runs.py.
"""
from __future__ import annotations

import math
import sys

import pytest

from piperack import interface, resources
from piperack.core import parameters as live
from piperack.nodes.parameters import IMPLICIT_PARAMETERS

from system_helpers import domain

pytestmark = [pytest.mark.ros]
SLOT = 23
CASE2 = resources.config_path('case2_inspection.yaml')


@pytest.fixture(scope='module')
def nodes():
    """The three nodes with live parameters, in one rclpy context of the test's own ROS domain."""
    import rclpy

    from piperack.nodes.arm_controller_node import ArmControllerNode
    from piperack.nodes.mpc_node import MpcNode
    from piperack.nodes.plant_node import PlantNode
    argv = sys.argv
    sys.argv = ['node', '--ros-args', '--params-file', str(CASE2)]
    rclpy.init(args=sys.argv, domain_id=domain(SLOT))
    built = {}
    try:
        built = {n.get_name(): n for n in (MpcNode(), ArmControllerNode(), PlantNode())}
        yield built
    finally:
        for node in built.values():
            node.destroy_node()
        rclpy.try_shutdown()
        sys.argv = argv


def _set(node, name, value):
    from rclpy.parameter import Parameter
    return node.set_parameters_atomically([Parameter(name, value=value)])


def _declared(node):
    return sorted(n for n in node.get_parameters_by_prefix('') if n not in IMPLICIT_PARAMETERS)


def test_every_parameter_has_a_descriptor_saying_live_or_fixed(nodes):
    for name, node in nodes.items():
        for param in _declared(node):
            d = node.describe_parameter(param)
            assert d.description, (name, param)
            assert d.read_only == (not live.is_live(name, param) and not live.follows(name, param)), (name, param)
    d = nodes[interface.MPC].describe_parameter('mpc.wheel_torque_limit')
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0.0, 1.0)  # the plant's


def test_a_set_of_a_fixed_parameter_is_refused_with_the_reason_and_changes_nothing(nodes):
    for name, node in nodes.items():
        for param in _declared(node):
            if live.is_live(name, param):
                continue
            before = node.get_parameter(param).value
            result = _set(node, param, before)
            assert not result.successful, (name, param)
            assert result.reason == live.fixed_reason(name, param)
            assert node.get_parameter(param).value == before
    result = _set(nodes[interface.MPC], 'use_sim_time', False)
    assert not result.successful and 'fixed at start' in result.reason


def _bad_values(spec, current):
    values = [math.nan, math.inf, -math.inf, spec.high + 1.0, spec.low - 1.0]
    if spec.low_open:
        values.append(spec.low)
    if spec.array:   # a ROS array holds one type: wrong types are whole arrays
        return [[v] + list(current[1:]) for v in values] + [list(current[:-1]), 5.0, ['a'] * len(current),
                                                             [True] * len(current)]
    return values + ['text', True, [1.0]]


@pytest.mark.parametrize('spec', live.LIVE, ids=lambda p: p.name)
def test_every_live_parameter_refuses_bad_values_and_applies_a_good_one_at_the_boundary(nodes, spec):
    node = nodes[spec.owner]
    before = node.get_parameter(spec.name).value
    current = list(before) if spec.array else before
    for value in _bad_values(spec, current):
        result = _set(node, spec.name, value)
        assert not result.successful and result.reason.startswith(spec.name), (value, result.reason)
        assert list(node.get_parameter(spec.name).value) == list(before) if spec.array else \
            node.get_parameter(spec.name).value == before
    assert node.parameter_changes(0.0) == []        # nothing refused waits for the boundary
    good = [min(spec.high, v + 0.5) for v in current] if spec.array else (
        0.5 * current if current > spec.low else spec.low + 0.5 * (min(spec.high, 1.0) - spec.low))
    assert _set(node, spec.name, good).successful
    changes = node.parameter_changes(1.0)
    assert [(c.name, c.old, c.new) for c in changes] == [(spec.name, current, good)]
    assert _set(node, spec.name, before).successful    # back, for the other tests
    node.parameter_changes(1.01)


def test_the_wheel_limit_may_not_exceed_the_plants(nodes):
    result = _set(nodes[interface.MPC], 'mpc.wheel_torque_limit', 1.2)
    assert not result.successful
    assert '(plant_node:plant.wheel_torque_limit = 1)' in result.reason


def test_an_undeclared_parameter_is_refused(nodes):
    from rclpy.exceptions import ParameterNotDeclaredException
    with pytest.raises(ParameterNotDeclaredException):
        _set(nodes[interface.MPC], 'mpc.no_such_key', 1.0)


def test_a_follower_takes_a_scheduled_integer_as_a_double(nodes):
    from rclpy.parameter import Parameter
    arm = nodes[interface.ARM]
    assert arm.store_parameters([Parameter('mpc.wheel_torque_limit', value=0.5)]).successful
    arm.parameter_guard.schedule.append(live.parse_change('50:mpc.wheel_torque_limit=1'))
    (change,) = arm.parameter_changes(50.0)
    assert (change.name, change.old, change.new) == ('mpc.wheel_torque_limit', 0.5, 1.0)
    assert arm.get_parameter('mpc.wheel_torque_limit').value == 1.0
