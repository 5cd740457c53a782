"""The launcher's wait for the graph (piperack.launch.supervise.wait_connected), with a stand-in graph."""
from __future__ import annotations

import pytest

from piperack import interface
from piperack.launch.supervise import RunFailed, wait_connected

RUNNING = {interface.PLANT, interface.MPC}


class Graph:
    """What the launcher's monitor answers about the node names it sees (a 0 s wait asks nothing else)."""

    def __init__(self, names: list[str]) -> None:
        self.names = names

    def get_node_names(self):
        return self.names


@pytest.mark.parametrize('names, says', [
    ([interface.PLANT, interface.LAUNCHER], 'not in the graph at all: mpc_node'),
    ([interface.PLANT, interface.MPC, interface.LAUNCHER],
     'every node is in the graph, some of their endpoints not discovered or not matched'),
])
def test_a_graph_that_never_connects_says_which_step_of_discovery_failed(names, says):
    with pytest.raises(RunFailed) as failed:
        wait_connected(Graph(names), None, RUNNING, 0.0, {'flag': False}, print)
    edges = '; '.join(f'{t}: {p} -> {s}' for t, p, s in interface.expected_edges(RUNNING)[:6])
    assert str(failed.value) == f'the graph did not connect within 0 s; missing: {edges}; {says}'
