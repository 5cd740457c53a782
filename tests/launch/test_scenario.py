"""Scenario loading, --set resolution and strict validation (piperack.launch.scenario), no processes."""
from __future__ import annotations

import subprocess
import sys

import pytest

from piperack import resources
from piperack.core.config import ConfigError
from piperack.launch import scenario as scn

CASE1 = resources.config_path('case1_stabilization.yaml')


def test_nodes_follow_the_blocks_in_start_order():
    s = scn.load_scenario(CASE1)
    assert s.nodes == ['mpc_node', 'arm_controller_node', 'plant_node']
    assert scn.load_scenario(resources.config_path('case2_inspection.yaml')).nodes[0] == 'planner_node'


def test_set_resolves_present_absent_and_explicit_keys():
    s = scn.apply_overrides(scn.load_scenario(CASE1), [
        'mpc.horizon=12',                    # present in /**
        'plant.noise.theta=0.02',            # present in plant_node
        'plant.mu=0.5',                      # absent: default of PlantParams, the plant's block holds `plant`
        'arm_controller.k_p=100.0',          # absent: arm_controller section held by arm_controller_node
        'plant_node.plant.gui=false',        # explicit block
    ])
    assert s.blocks['/**']['mpc']['horizon'] == 12
    assert s.blocks['plant_node']['plant']['noise']['theta'] == 0.02
    assert s.blocks['plant_node']['plant']['mu'] == 0.5
    assert s.blocks['arm_controller_node']['arm_controller']['k_p'] == 100.0
    assert s.blocks['plant_node']['plant']['gui'] is False
    assert s.overrides['mpc.horizon'] == 12
    built = scn.validate(s)
    assert built['mpc_node']['mpc'].horizon == 12 and built['plant_node']['plant'].mu == 0.5


@pytest.mark.parametrize('assignment, message', [
    ('mpc.horizn=3', 'mpc.horizn: unknown key'),
    ('nothing=3', 'nothing: unknown key'),
    ('=3', 'expected KEY=VALUE'),
    ('mpc.horizon', 'expected KEY=VALUE'),
    ('mpc.horizon={a: 1}', 'one key at a time'),
])
def test_bad_assignments(assignment, message):
    with pytest.raises(ConfigError, match=message):
        scn.apply_overrides(scn.load_scenario(CASE1), [assignment])


def test_wrong_type_fails_validation_naming_the_key():
    s = scn.apply_overrides(scn.load_scenario(CASE1), ['mpc.horizon=1.5'])
    with pytest.raises(ConfigError, match='mpc.horizon: expected an integer'):
        scn.validate(s)


def test_effective_file_round_trips(tmp_path):
    s = scn.apply_overrides(scn.load_scenario(CASE1), ['run.duration=1.5'])
    path = s.write(tmp_path / 'scenario.yaml')
    again = scn.load_scenario(path)
    assert again.run_params().duration == 1.5
    assert again.blocks == s.blocks


def test_checking_a_scenario_imports_no_node_and_nothing_they_run_with():
    """A launcher checks every section of every node (with the bridge, recorder and Foxglove blocks of
    --bridge, --bag-dir, --foxglove) from the parameters' modules alone: none of the nodes' modules, nor
    rclpy, OSQP, SciPy, PyBullet, rosbags or zenoh, is imported for it."""
    code = '''
import sys
from piperack import interface, resources
from piperack.launch import scenario as scn
for name in ('case1_stabilization.yaml', 'case2_inspection.yaml', 'case2_nominal.yaml', 'arm_assist.yaml'):
    s = scn.load_scenario(resources.config_path(name))
    for node in (interface.RECORDER, interface.BRIDGE, interface.FOXGLOVE):
        s.blocks.setdefault(node, {})
    scn.validate(s)
heavy = ('rclpy', 'osqp', 'scipy', 'pybullet', 'rosbags', 'zenoh', *interface.NODE_MODULES.values())
print(sorted(m for m in heavy if m in sys.modules))
'''
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '[]'
