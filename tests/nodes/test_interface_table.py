"""The interface table is one table: docs/INTERFACES.md and the README carry graph.interface_table()."""
from __future__ import annotations

from pathlib import Path

from piperack.launch import graph

ROOT = Path(__file__).resolve().parents[2]


def test_interfaces_md_and_readme_carry_the_generated_table():
    table = graph.interface_table()
    assert table in (ROOT / 'docs' / 'INTERFACES.md').read_text()
    assert table in (ROOT / 'README.md').read_text()


def test_every_topic_has_a_known_publisher_and_subscribers():
    nodes = set(graph.NODE_MODULES) | {graph.LAUNCHER, 'every node', 'all nodes'}
    for t in graph.TOPICS:
        assert t.publisher in nodes, t
        assert set(t.subscribers) <= nodes, t
        assert t.qos in ('reliable', 'requests', 'latched', 'series'), t


def test_expected_edges_follow_the_running_nodes():
    case1 = set(graph.expected_edges({graph.PLANT, graph.MPC, graph.ARM, graph.LAUNCHER}))
    assert ('/joint_states', graph.PLANT, graph.MPC) in case1
    assert ('/rover/wheel_torques', graph.MPC, graph.ARM) in case1
    assert not any(graph.PLANNER in e for e in case1)
    with_recorder = graph.expected_edges({graph.PLANT, graph.MPC, graph.ARM, graph.RECORDER})
    assert not any(e[2] == graph.RECORDER for e in with_recorder)  # observers are not waited for
