"""The state of one control period from several topics: samples matched by their stamp.

A controller answers the state of t_k only when every input it needs carries the stamp t_k (the
plant stamps /joint_states, /rover/odom and /probe/wrench of one period alike).  With the plant one
period ahead of the controllers (piperack.runtime.schedule, delay 1) the samples of two periods can
be in flight at once, and the topics' callbacks interleave in any order: the samples are kept by
stamp, so no period is mixed with another and none is skipped in lockstep.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

KEEP_STAMPS = 8  # periods kept per input: more than any lockstep backlog, bounded in realtime


@dataclass
class StampedInputs:
    """Samples of the inputs ``names`` by stamp [ns]; :meth:`due` says which period to answer."""

    names: Sequence[str]
    samples: dict[str, dict[int, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.samples = {n: {} for n in self.names}

    def put(self, name: str, stamp_ns: int, value: Any) -> None:
        store = self.samples[name]
        store[stamp_ns] = value
        if len(store) > KEEP_STAMPS:
            del store[min(store)]

    def due(self, answered_ns: int, oldest_first: bool) -> int | None:
        """The stamp to answer next: complete (every input present) and after ``answered_ns``; the
        oldest one when ``oldest_first`` (lockstep: every period is answered, in order), else the
        newest (realtime: a late controller skips to the present).  None if there is none yet."""
        complete = set.intersection(*(set(s) for s in self.samples.values()))
        stamps = [s for s in complete if s > answered_ns]
        if not stamps:
            return None
        return min(stamps) if oldest_first else max(stamps)

    def take(self, stamp_ns: int) -> dict[str, Any]:
        """The inputs of ``stamp_ns``; everything up to it is dropped."""
        out = {n: s[stamp_ns] for n, s in self.samples.items()}
        for store in self.samples.values():
            for old in [t for t in store if t <= stamp_ns]:
                del store[old]
        return out

    def latest(self, name: str) -> tuple[int, Any] | None:
        """The newest sample of one input (stamp, value), if any."""
        store = self.samples[name]
        if not store:
            return None
        t = max(store)
        return t, store[t]
