"""Input freshness in sim time: the controllers' and the plant's watchdogs."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Freshness:
    """Watchdog on one input, in sim time: stale once nothing newer than ``max_periods`` control
    periods has arrived (or nothing at all yet).  Times in ns of sim time."""

    period_ns: int
    max_periods: int
    last_ns: int | None = None

    def update(self, ns: int) -> None:
        self.last_ns = ns if self.last_ns is None else max(self.last_ns, ns)

    def age_periods(self, now_ns: int) -> float:
        if self.last_ns is None:
            return float('inf')
        return (now_ns - self.last_ns) / self.period_ns

    def stale(self, now_ns: int) -> bool:
        return self.age_periods(now_ns) > self.max_periods

    def needs_hold(self, now_ns: int, answered_ns: int) -> bool:
        """True when a controller must send its safe hold at sim time ``now_ns``: it has had a valid
        state once (before that the plant's own handshake and watchdog cover the start), that state is
        stale, and nothing has been answered for ``now_ns`` yet."""
        return self.last_ns is not None and self.stale(now_ns) and now_ns > answered_ns


def held_period_answered(now_ns: int, period_ns: int) -> int:
    """The newest period a controller counts as answered after its watchdog hold at sim time ``now_ns``.

    The hold answers period t_k = ``now_ns`` only until the state of t_k comes: the plant publishes
    /clock(t_k) before that state, so a controller usually holds on the clock and then receives the
    state of the same period, which the control law must still answer (the plant keeps the newest
    command of a stamp).  Counting t_k itself as answered would leave every later state's period
    answered by the hold that came first on its clock, and the controller would hold for good.
    States older than t_k stay unanswered.
    """
    return now_ns - period_ns
