"""The plant's command gate: which command samples may drive the robot (docs/INTERFACES.md).

Two checks, in this order, before a command is kept for its step:

- :func:`check_command` — the content: names and lengths (done by the parse), no NaN, no torque
  beyond the limits (the controllers never exceed them: such a command comes from a faulty or foreign
  publisher), a wheel command's velocity field only as the brake request (all 0), and no stamp ahead
  of the plant.
- :class:`OriginRule` — the origin: the commands of one input are one stream, the DDS writer's
  publication sequence numbers counting up by one (rclpy's MessageInfo carries no writer id, so the
  sequence is the only per-sample mark of a writer).  A sample that does not continue the stream is
  judged against the graph (the publishers on the topic, with their node names as discovery reports
  them):

  * no identified foreign publisher on the topic: accepted (samples of the stream were lost);
  * a writer of the expected node that this gate has not seen before, and a sequence number a fresh
    writer can have (<= ``SEQUENCE_GAP``): the node was restarted, the stream follows the new writer.
    The dead writer's entry can stay in the graph for seconds after a kill (DDS expires it by its
    lease), so it is not "another publisher": it is a writer this gate has seen;
  * a writer whose node is not known yet (discovery lists an endpoint before its node name): the sample
    is refused for now, and the next one is judged again once discovery has named it;
  * a skip of at most ``SEQUENCE_GAP`` numbers ahead (samples lost while another publisher is present);
  * anything else comes from a foreign publisher: refused, with the reason.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

# Sequence numbers a stream may skip while another publisher is on its topic (samples lost on the
# way), and the largest first number a new writer's stream may show (the first samples can be lost
# to discovery): a long-running foreign writer's count is unlikely to fall within them.
SEQUENCE_GAP = 20
LIMIT_TOLERANCE = 1e-6  # relative: commands at their limit to rounding are not over it
# rmw's name for an endpoint whose node is not known yet (its participant's graph info is pending).
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


class CommandRefused(ValueError):
    """A command sample that must not drive the robot; the message says why."""


@dataclass(frozen=True)
class Writer:
    """One publisher on a topic as the graph lists it: endpoint gid and node name."""

    gid: tuple[int, ...]
    node: str


def check_command(names: Sequence[str], effort: np.ndarray, velocity: np.ndarray, limit: np.ndarray | float,
                  stamp_ns: int, plant_ns: int, wheel: bool) -> None:
    """Refuse (CommandRefused) a parsed command whose content must not be applied.

    ``effort`` [N m] per joint against ``limit`` [N m] (scalar or per joint); ``velocity`` only on a
    wheel command, all 0 (the brake request); ``stamp_ns`` not after the plant's time ``plant_ns``."""
    if wheel and np.any(velocity != 0.0):
        raise CommandRefused('velocity: a wheel command may carry velocity 0 only (the brake request)')
    limits = np.broadcast_to(np.asarray(limit, dtype=float), effort.shape)
    over = np.abs(effort) > limits * (1.0 + LIMIT_TOLERANCE)
    if np.any(over):
        i = int(np.flatnonzero(over)[0])
        raise CommandRefused(f'effort of {names[i]} = {effort[i]:.4g} N m exceeds the limit {limits[i]:.4g} N m')
    if stamp_ns > plant_ns:
        raise CommandRefused(f'stamp {stamp_ns} ns is ahead of the plant ({plant_ns} ns)')


@dataclass
class OriginRule:
    """The stream of one command input, bound to ``expected_node``'s writer (see the module text)."""

    expected_node: str
    next_seq: int | None = None
    seen: set[tuple[int, ...]] = field(default_factory=set)

    def check(self, seq: int, graph: Callable[[], Sequence[Writer]]) -> str | None:
        """None if the sample with publication sequence ``seq`` may come from the expected node (the
        stream then continues from it); otherwise the reason to refuse it.  ``graph()`` lists the
        topic's publishers; it is called only when the sample does not continue the stream."""
        if self.next_seq is None or seq == self.next_seq:
            if not self.seen:
                self._learn(graph())
            self.next_seq = seq + 1
            return None
        writers = graph()
        foreign = [w for w in writers if w.node not in (self.expected_node, UNKNOWN_NODE)]
        unnamed = [w for w in writers if w.node == UNKNOWN_NODE]
        fresh = [w for w in writers if w.node == self.expected_node and w.gid not in self.seen]
        restart = bool(fresh) and seq <= SEQUENCE_GAP          # the new writer is the stream
        alone = not foreign and not unnamed                    # samples lost: the stream's writer is alone
        skipped = self.next_seq < seq <= self.next_seq + SEQUENCE_GAP   # lost beside another publisher
        if restart or alone or skipped:
            self._follow(seq, writers)
            return None
        if unnamed and not foreign:
            return (f'publication sequence {seq} does not continue the stream of {self.expected_node} '
                    f'(next {self.next_seq}) and {len(unnamed)} publisher(s) on the topic are not named by '
                    f'discovery yet: refused until they are')
        return (f'publication sequence {seq} does not continue the stream of {self.expected_node} '
                f'(next {self.next_seq}) while {len(foreign)} other publisher(s) are on the topic')

    def _follow(self, seq: int, writers: Sequence[Writer]) -> None:
        self.next_seq = seq + 1
        self._learn(writers)

    def _learn(self, writers: Sequence[Writer]) -> None:
        self.seen.update(w.gid for w in writers if w.node == self.expected_node)
