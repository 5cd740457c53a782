"""`piperack run --restart NODE`: which nodes may be restarted (piperack.launch.restart.check_restart), and
the option reaching RunOptions; the restart itself is tested with real processes in tests/faults."""
from __future__ import annotations

import pytest

from piperack.cli.run_cmd import parser
from piperack.core.config import ConfigError
from piperack.launch.restart import RESTARTABLE, check_restart

NODES = ['mpc_node', 'arm_controller_node', 'plant_node']


def test_the_controllers_may_be_restarted():
    assert check_restart(('mpc_node', 'arm_controller_node'), NODES) == {'mpc_node', 'arm_controller_node'}
    assert check_restart((), NODES) == frozenset()


@pytest.mark.parametrize('name, message', [
    ('plant_node', '--restart plant_node: only mpc_node, arm_controller_node, planner_node, zenoh_bridge_node'),
    ('recorder_node', '--restart recorder_node: only'),
    ('planner_node', '--restart planner_node: not a node of this run'),
    ('mpc', '--restart mpc: only'),
])
def test_a_node_that_cannot_continue_the_run_is_refused(name, message):
    with pytest.raises(ConfigError, match=message.replace('-', r'\-')):
        check_restart((name,), NODES)


def test_the_option_is_repeatable():
    args = parser().parse_args(['s.yaml', '--restart', 'mpc_node', '--restart', 'arm_controller_node'])
    assert args.restart == ['mpc_node', 'arm_controller_node']
    assert 'plant_node' not in RESTARTABLE and 'recorder_node' not in RESTARTABLE
