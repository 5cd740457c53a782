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
