"""The live view's parameter names and values: foxglove_bridge's names, ROS values to Foxglove's and back
(the bridge itself, over DDS: tests/system/test_viewer_parameters.py)."""
from __future__ import annotations

import pytest
from foxglove.websocket import ParameterType as FoxgloveType
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter, parameter_value_to_python

from piperack.nodes import parameter_bridge as pb


def test_names_split_at_the_first_dot_after_the_node():
    assert pb.split_name('/mpc_node.mpc.horizon') == ('/mpc_node', 'mpc.horizon')
    assert pb.split_name('/robot1/mpc_node.mpc.horizon') == ('/robot1/mpc_node', 'mpc.horizon')
    assert pb.full_name('/mpc_node', 'mpc.horizon') == '/mpc_node.mpc.horizon'
    for bad in ('mpc.horizon', '/mpc_node', '/mpc_node.', 'horizon'):
        with pytest.raises(ValueError, match='not a parameter name'):
            pb.split_name(bad)


@pytest.mark.parametrize('kind, value', [
    (Parameter.Type.BOOL, True), (Parameter.Type.INTEGER, 10), (Parameter.Type.DOUBLE, 1.0),
    (Parameter.Type.STRING, 'urdf'), (Parameter.Type.BYTE_ARRAY, [b'a', b'\x00']),
    (Parameter.Type.BOOL_ARRAY, [True, False]), (Parameter.Type.INTEGER_ARRAY, [1, 2]),
    (Parameter.Type.DOUBLE_ARRAY, [1.0, 2.5]), (Parameter.Type.STRING_ARRAY, ['a', 'b'])])
def test_every_ros_type_goes_to_foxglove_and_back_unchanged(kind, value):
    ros = Parameter('x', kind, value).get_parameter_value()
    fox = pb.to_foxglove('/mpc_node.x', ros)
    assert fox.name == '/mpc_node.x'
    back = pb.to_ros('x', fox.get_value(), fox.type, ros.type)
    assert back.value.type == ros.type
    assert parameter_value_to_python(back.value) == parameter_value_to_python(ros)


def test_a_double_keeps_its_type_on_the_wire_and_a_whole_number_for_a_double_is_a_double():
    fox = pb.to_foxglove('/n.x', Parameter('x', Parameter.Type.DOUBLE, 2.0).get_parameter_value())
    assert fox.type == FoxgloveType.Float64
    assert pb.to_ros('x', 2, None, ParameterType.PARAMETER_DOUBLE).value.double_value == 2.0
    assert pb.to_ros('x', 2, FoxgloveType.Float64, None).value.type == ParameterType.PARAMETER_DOUBLE
    assert pb.to_ros('x', 2, None, None).value.type == ParameterType.PARAMETER_INTEGER
    assert pb.to_ros('x', [1, 2], None, ParameterType.PARAMETER_DOUBLE_ARRAY).value.double_array_value.tolist() \
        == [1.0, 2.0]


@pytest.mark.parametrize('value, message', [(None, 'no value'), ({'a': 1}, 'dict'), ([1, 'a'], 'mixed'),
                                            ([], 'do not agree|Type')])
def test_what_ros_cannot_hold_is_refused_naming_it(value, message):
    with pytest.raises(ValueError, match=message):
        pb.to_ros('x', value, None, ParameterType.PARAMETER_DOUBLE)
