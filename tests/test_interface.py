"""The interface table is one table: docs/INTERFACES.md carries interface.interface_table() (the README
links to it)."""
from __future__ import annotations

from pathlib import Path

from piperack import interface

ROOT = Path(__file__).resolve().parents[1]


def test_interfaces_md_carries_the_generated_table_and_the_readme_links_to_it():
    table = interface.interface_table()
    assert table in (ROOT / 'docs' / 'INTERFACES.md').read_text()
    assert '](docs/INTERFACES.md)' in (ROOT / 'README.md').read_text()


def test_every_topic_has_a_known_publisher_and_subscribers():
    nodes = set(interface.NODE_MODULES) | {interface.LAUNCHER, 'every node', 'all nodes'}
    for t in interface.TOPICS:
        assert t.publisher in nodes, t
        assert set(t.subscribers) <= nodes, t
        assert t.qos in ('reliable', 'requests', 'latched', 'series'), t


def test_expected_edges_follow_the_running_nodes():
    case1 = set(interface.expected_edges({interface.PLANT, interface.MPC, interface.ARM, interface.LAUNCHER}))
    assert (interface.JOINT_STATES, interface.PLANT, interface.MPC) in case1
    assert (interface.WHEEL_TORQUES, interface.MPC, interface.ARM) in case1
    assert not any(interface.PLANNER in e for e in case1)
    with_recorder = interface.expected_edges({interface.PLANT, interface.MPC, interface.ARM, interface.RECORDER})
    assert not any(e[2] == interface.RECORDER for e in with_recorder)  # observers are not waited for
