"""What would free an infeasible whole-arm reference, from the binding constraints as data."""
from __future__ import annotations

from piperack import resources
from piperack.core.arm_reference import Binding
from piperack.core.params import load_description
from piperack.launch.feasibility import what_would_free

DESC = load_description(resources.config_path('robot.yaml'))


def test_each_kind_of_binding_names_its_remedy():
    binding = (Binding('position', joint='arm_joint_2', upper=True), Binding('position', joint='arm_joint_7'),
               Binding('velocity', joint='arm_joint_3'), Binding('clearance', pair=('arm_link_19', 'inspected_pipe')),
               Binding('clearance', pair=('arm_link_3', 'support_pipe')))
    text = what_would_free(binding, DESC)
    assert text.startswith('; it may be freed by: a wider range of arm_joint_2 (arm.tilt_limit); or a wider range '
                           'of arm_joint_7 (arm.module_limit); or a slower plan')
    assert 'a wider gap between the pipes (now 0.480 m apart' in text
    assert text.endswith('or another start angle (scenario.initial_theta and plant.initial_theta)')


def test_no_binding_no_remedy_and_link_pairs_name_none():
    assert what_would_free((), DESC) == ''
    assert what_would_free((Binding('clearance', pair=('arm_link_3', 'arm_link_9')),), DESC) == ''
    assert str(Binding('position', joint='arm_joint_2', upper=True)) == 'position limit of arm_joint_2 (upper)'
