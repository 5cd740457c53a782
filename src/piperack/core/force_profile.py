"""Force reference f_des(t) of Case 2 (Sec. 8.2, Fig. 9): plateaus of 3, 6 and 9 N reached by ramps.

The paper asks for a smooth "ramp force profile"; the authors' code steps the reference.  piperack
ramps from one plateau to the next with the same quintic as the time law (Sec. 5): ramp k starts at
``ramp_start_s[k]`` and lasts ``ramp_duration_s``, from the previous level (0 N before the first
ramp) to ``levels_N[k]``.  So f_des and its first two derivatives are continuous.  The force is the
magnitude along the probe's z axis (the force-controlled direction of eq. 11), in N.
"""
from __future__ import annotations

from dataclasses import dataclass

from piperack.core.time_law import quintic


@dataclass(frozen=True)
class ForceProfile:
    """Plateau levels [N], ramp start times [s] (one per level, increasing) and ramp duration [s]."""

    levels_N: tuple[float, ...] = (3.0, 6.0, 9.0)
    ramp_start_s: tuple[float, ...] = (11.0, 23.0, 37.0)
    ramp_duration_s: float = 2.0

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        if len(self.levels_N) != len(self.ramp_start_s) or not self.levels_N:
            raise ValueError(f'levels_N and ramp_start_s need the same (non-zero) length, got '
                             f'{len(self.levels_N)} and {len(self.ramp_start_s)}')
        if self.ramp_duration_s <= 0.0:
            raise ValueError(f'ramp_duration_s: must be > 0, got {self.ramp_duration_s}')
        for k in range(1, len(self.ramp_start_s)):
            if self.ramp_start_s[k] < self.ramp_start_s[k - 1] + self.ramp_duration_s:
                raise ValueError(f'ramp_start_s[{k}]={self.ramp_start_s[k]} starts before ramp {k - 1} '
                                 f'ends ({self.ramp_start_s[k - 1] + self.ramp_duration_s})')

    def _ramps(self):
        previous = 0.0
        for start, level in zip(self.ramp_start_s, self.levels_N):
            yield start, previous, level
            previous = level

    def value(self, t: float) -> float:
        """f_des(t) [N]."""
        f = 0.0
        for start, lo, hi in self._ramps():
            if t <= start:
                break
            f = lo + (hi - lo) * quintic((t - start) / self.ramp_duration_s)[0]
        return f

    def rate(self, t: float) -> float:
        """Rate of the force reference, d f_des / dt [N/s]."""
        for start, lo, hi in self._ramps():
            if start < t < start + self.ramp_duration_s:
                return (hi - lo) * quintic((t - start) / self.ramp_duration_s)[1] / self.ramp_duration_s
        return 0.0

    @property
    def contact_time(self) -> float:
        """When the reference first leaves 0 N [s]."""
        return self.ramp_start_s[0]
