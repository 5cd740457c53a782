"""The plant's command gate (piperack.runtime.gate): content checks and the origin rule."""
from __future__ import annotations

import numpy as np
import pytest

from piperack.runtime.gate import SEQUENCE_GAP, UNKNOWN_NODE, CommandRefused, OriginRule, Writer, check_command

MPC = 'mpc_node'
OLD, NEW, FOREIGN = (1,), (2,), (3,)


def graph_of(*writers):
    calls = []

    def graph():
        calls.append(1)
        return list(writers)
    graph.calls = calls
    return graph


def test_content_checks_name_what_is_wrong():
    names = ('wheel_1', 'wheel_2')
    check_command(names, np.array([1.0, -1.0]), np.array([]), 1.0, 0, 0, wheel=True)   # at the limit
    with pytest.raises(CommandRefused, match='effort of wheel_2 = -1.5 N m exceeds the limit 1 N m'):
        check_command(names, np.array([0.0, -1.5]), np.array([]), 1.0, 0, 0, wheel=True)
    with pytest.raises(CommandRefused, match='velocity 0 only'):
        check_command(names, np.zeros(2), np.array([0.0, 0.1]), 1.0, 0, 0, wheel=True)
    with pytest.raises(CommandRefused, match='ahead of the plant'):
        check_command(names, np.zeros(2), np.array([]), 1.0, 20, 10, wheel=True)
    check_command(names, np.zeros(2), np.zeros(2), 1.0, 0, 0, wheel=True)               # the brake request


def test_a_continuing_stream_never_reads_the_graph_after_binding():
    rule = OriginRule(MPC)
    graph = graph_of(Writer(OLD, MPC))
    for seq in range(1, 50):
        assert rule.check(seq, graph) is None
    assert len(graph.calls) == 1          # bound once, then the sequence alone


def test_a_restart_is_followed_while_the_dead_writer_is_still_listed():
    rule = OriginRule(MPC)
    for seq in range(1, 96):
        assert rule.check(seq, graph_of(Writer(OLD, MPC))) is None
    # kill -9 and a restart: DDS still lists the dead writer, discovery has not named the new one yet
    pending = graph_of(Writer(OLD, MPC), Writer(NEW, UNKNOWN_NODE))
    assert 'not named by discovery yet' in rule.check(1, pending)
    # ...then it has: the new writer of the expected node is the stream; the dead one is no "other"
    assert rule.check(2, graph_of(Writer(OLD, MPC), Writer(NEW, MPC))) is None
    assert rule.check(3, graph_of(Writer(OLD, MPC), Writer(NEW, MPC))) is None


def test_a_restart_beside_a_foreign_publisher_needs_a_fresh_writer_count():
    rule = OriginRule(MPC)
    for seq in range(1, 96):
        rule.check(seq, graph_of(Writer(OLD, MPC), Writer(FOREIGN, 'injector')))
    both = graph_of(Writer(OLD, MPC), Writer(NEW, MPC), Writer(FOREIGN, 'injector'))
    assert rule.check(3, both) is None                       # the new writer's stream starts low
    foreign = rule.check(500, both)
    assert foreign is not None and 'other publisher' in foreign


def test_a_foreign_publisher_is_refused_and_the_genuine_stream_goes_on():
    rule = OriginRule(MPC)
    graph = graph_of(Writer(OLD, MPC), Writer(FOREIGN, 'injector'))
    for seq in range(1, 40):
        assert rule.check(seq, graph) is None
    reason = rule.check(7, graph)                            # the injector's own count
    assert 'does not continue the stream of mpc_node (next 40) while 1 other publisher(s)' in reason
    assert rule.check(40, graph) is None


def test_lost_samples_are_tolerated():
    rule = OriginRule(MPC)
    alone = graph_of(Writer(OLD, MPC))
    rule.check(1, alone)
    assert rule.check(500, alone) is None                     # alone on the topic: any gap
    crowded = graph_of(Writer(OLD, MPC), Writer(FOREIGN, 'injector'))
    assert rule.check(501 + SEQUENCE_GAP, crowded) is None    # beside another: a bounded gap
    assert rule.check(600 + 2 * SEQUENCE_GAP, crowded) is not None
