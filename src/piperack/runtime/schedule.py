"""Which command a plant step applies: the step schedule of lockstep and realtime alike.

A command carries the stamp of the state it answers (docs/INTERFACES.md).  With
``command_delay_periods`` d = 0 the plant applies, during step k (sim time [t_k, t_k+1)), the commands
answering the state of t_k: physics waits for the controllers, which wait for the physics.  With
d = 1 (the default, what a robot does) it applies the commands answering the state of t_(k-1): the
controllers compute the answer to t_k while the physics of step k runs, so the two overlap on two
cores, and in realtime the controllers have a whole period for their answer.  Step 0 applies the
answer to t_0 in both cases (the start handshake waits for it).  docs/SYSTEM.md has the measured
effect of the delay on the paper's table.
"""
from __future__ import annotations

from dataclasses import dataclass

COMMAND_DELAYS = (0, 1)


def command_step(k: int, delay_periods: int) -> int:
    """The step whose state the commands applied in step ``k`` answer."""
    if delay_periods not in COMMAND_DELAYS:
        raise ValueError(f'command_delay_periods: must be one of {COMMAND_DELAYS}, got {delay_periods}')
    return max(k - delay_periods, 0)


def command_stamp_ns(k: int, delay_periods: int, period_ns: int) -> int:
    """The stamp [ns of sim time] of the commands step ``k`` applies."""
    return command_step(k, delay_periods) * period_ns


@dataclass
class WallClockSchedule:
    """The wall-clock deadlines of a realtime run: period k ends at ``anchor + (k + 1) period`` [s of
    ``time.monotonic()``].

    A period that ends after its deadline is an overrun.  Managed (``manage_overruns``, the default, as
    ros2_control's controller manager does with ``overruns.manage``), the schedule goes on from the
    late end: the anchor moves by the lateness, so the next period is a whole one and sim time falls
    behind wall time by that much (``slip`` [s], in total).  Unmanaged, the anchor stays: later periods
    start late, and the plant runs them back to back without waiting until their slack has made the
    lateness up, each giving the controllers less than a period for their answer (docs/SYSTEM.md,
    "Overruns")."""

    anchor: float
    period: float
    manage_overruns: bool = True
    slip: float = 0.0

    def due(self, k: int) -> float:
        """The deadline [s] of period ``k`` (the step from t_k to t_(k+1))."""
        return self.anchor + (k + 1) * self.period

    def overrun(self, k: int, now: float) -> float:
        """How late [s] period ``k`` ended at ``now`` (0.0 when on time); a managed overrun moves the
        anchor so that period ``k`` ends at ``now``."""
        late = now - self.due(k)
        if late <= 0.0:
            return 0.0
        if self.manage_overruns:
            self.anchor += late
            self.slip += late
        return late


MISS_WINDOW = 100          # periods the realtime verdict looks back over (1 s at 100 Hz)
BEHIND_ABOVE = 0.05        # miss ratio in the window that makes a run "behind real time"
KEPT_BELOW = 0.01          # ... and the ratio below which it keeps real time again


class DeadlineMonitor:
    """The realtime verdict over the last MISS_WINDOW periods (judged once the window is full):
    behind real time once more than BEHIND_ABOVE of them missed their deadline, keeping it again below
    KEPT_BELOW (hysteresis, so a verdict does not flicker)."""

    def __init__(self, window: int = MISS_WINDOW) -> None:
        self.window = window
        self._flags: list[bool] = []
        self.behind = False

    @property
    def ratio(self) -> float:
        return sum(self._flags) / len(self._flags) if self._flags else 0.0

    def record(self, missed: bool) -> bool:
        """Add one period; True when the verdict changed."""
        self._flags.append(missed)
        if len(self._flags) > self.window:
            del self._flags[0]
        before = self.behind
        if len(self._flags) == self.window:   # a start-up hiccup alone is no verdict
            if not self.behind and self.ratio > BEHIND_ABOVE:
                self.behind = True
            elif self.behind and self.ratio < KEPT_BELOW:
                self.behind = False
        return self.behind != before
